#include "i2x/io/serial_port.h"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace i2x::io {
namespace {

bool baud_constant(int baud, speed_t* out) {
  switch (baud) {
    case 9600:
      *out = B9600;
      return true;
    case 19200:
      *out = B19200;
      return true;
    case 38400:
      *out = B38400;
      return true;
    case 57600:
      *out = B57600;
      return true;
    case 115200:
      *out = B115200;
      return true;
    case 230400:
      *out = B230400;
      return true;
    case 460800:
      *out = B460800;
      return true;
    case 921600:
      *out = B921600;
      return true;
    default:
      return false;
  }
}

}  // namespace

std::optional<SerialPort> SerialPort::open(const SerialPortConfig& config, std::string* error) {
  speed_t speed{};
  if (!baud_constant(config.baud, &speed)) {
    *error = "unsupported baud rate " + std::to_string(config.baud);
    return std::nullopt;
  }
  const int fd = ::open(config.path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    *error = config.path + ": " + std::strerror(errno);
    return std::nullopt;
  }
  SerialPort port(fd);
  termios tio{};
  if (tcgetattr(fd, &tio) != 0) {
    *error = config.path + ": not a terminal: " + std::strerror(errno);
    return std::nullopt;
  }
  cfmakeraw(&tio);
  tio.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | PARENB | CRTSCTS | CSIZE);
  tio.c_cflag |= CS8 | CLOCAL | CREAD;
  tio.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF | IXANY);
  // VMIN 1 with O_NONBLOCK: "no data" is EAGAIN, so read() == 0 means hang-up.
  tio.c_cc[VMIN] = 1;
  tio.c_cc[VTIME] = 0;
  if (cfsetispeed(&tio, speed) != 0 || cfsetospeed(&tio, speed) != 0 ||
      tcsetattr(fd, TCSANOW, &tio) != 0) {
    *error = config.path + ": termios: " + std::strerror(errno);
    return std::nullopt;
  }
  return port;
}

SerialPort::SerialPort(SerialPort&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}

SerialPort& SerialPort::operator=(SerialPort&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) close(fd_);
    fd_ = std::exchange(other.fd_, -1);
  }
  return *this;
}

SerialPort::~SerialPort() {
  if (fd_ >= 0) close(fd_);
}

int SerialPort::read(std::span<uint8_t> out) {
  const ssize_t n = ::read(fd_, out.data(), out.size());
  if (n > 0) return static_cast<int>(n);
  if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) return 0;
  return -1;  // EIO after hang-up; n == 0 on a closed line
}

bool SerialPort::wait_readable(int timeout_ms) const {
  pollfd p{fd_, POLLIN, 0};
  return poll(&p, 1, timeout_ms) > 0 && (p.revents & POLLIN) != 0;
}

}  // namespace i2x::io
