// A serial line (RS-232/485 adapter or pty) in raw 8N1 mode, non-blocking.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>

namespace i2x::io {

struct SerialPortConfig {
  std::string path = "/dev/ttyUSB0";
  int baud = 115200;  // one of the standard termios rates
};

class SerialPort {
 public:
  // open(O_NONBLOCK | O_NOCTTY) and termios: raw, 8N1, no flow control,
  // VMIN 1, VTIME 0. Fails readably (no such device, unsupported baud).
  static std::optional<SerialPort> open(const SerialPortConfig& config, std::string* error);

  SerialPort(SerialPort&& other) noexcept;
  SerialPort& operator=(SerialPort&& other) noexcept;
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;
  ~SerialPort();

  // Bytes read now (0 when none are waiting); -1 when the line is gone (hang-up,
  // I/O error): close it and open it again.
  int read(std::span<uint8_t> out);
  bool wait_readable(int timeout_ms) const;
  int fd() const { return fd_; }

 private:
  explicit SerialPort(int fd) : fd_(fd) {}
  int fd_ = -1;
};

}  // namespace i2x::io
