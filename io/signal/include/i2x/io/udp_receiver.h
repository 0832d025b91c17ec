// A non-blocking UDP socket for datagram feeds such as the controller's TSCBM
// SPaT stream. Receives into caller memory; an oversized datagram is counted
// and dropped, never cut short and passed on.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>

namespace i2x::io {

struct UdpReceiverConfig {
  std::string bind_address = "0.0.0.0";
  uint16_t port = 6053;  // V2X-Hub's default TSCBM port; 0 = any (tests)
};

enum class UdpError : uint8_t { kOversized, kReceive, kCount };
const char* to_string(UdpError error);

class UdpReceiver {
 public:
  static std::optional<UdpReceiver> open(const UdpReceiverConfig& config, std::string* error);

  UdpReceiver(UdpReceiver&& other) noexcept;
  UdpReceiver& operator=(UdpReceiver&& other) noexcept;
  UdpReceiver(const UdpReceiver&) = delete;
  UdpReceiver& operator=(const UdpReceiver&) = delete;
  ~UdpReceiver();

  // One datagram into buffer: its size, 0 when none is waiting, -1 after a
  // socket error. Datagrams larger than the buffer are skipped (bounded per call).
  int receive(std::span<uint8_t> buffer);
  bool wait_readable(int timeout_ms) const;
  uint16_t port() const { return port_; }  // the bound port (useful with port 0)
  uint64_t count(UdpError error) const { return errors_[static_cast<size_t>(error)]; }

 private:
  UdpReceiver(int fd, uint16_t port) : fd_(fd), port_(port) {}
  int fd_ = -1;
  uint16_t port_ = 0;
  std::array<uint64_t, static_cast<size_t>(UdpError::kCount)> errors_{};
};

}  // namespace i2x::io
