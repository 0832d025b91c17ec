#include "i2x/io/udp_receiver.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace i2x::io {

const char* to_string(UdpError error) {
  switch (error) {
    case UdpError::kOversized:
      return "oversized";
    case UdpError::kReceive:
      return "receive";
    case UdpError::kCount:
      break;
  }
  return "none";
}

std::optional<UdpReceiver> UdpReceiver::open(const UdpReceiverConfig& config, std::string* error) {
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(config.port);
  if (inet_pton(AF_INET, config.bind_address.c_str(), &address.sin_addr) != 1) {
    *error = "not an IPv4 address: " + config.bind_address;
    return std::nullopt;
  }
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    *error = std::string("socket(AF_INET, SOCK_DGRAM): ") + std::strerror(errno);
    return std::nullopt;
  }
  UdpReceiver receiver(fd, config.port);
  if (bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
    *error = "bind " + config.bind_address + ":" + std::to_string(config.port) + ": " +
             std::strerror(errno);
    return std::nullopt;
  }
  socklen_t size = sizeof address;
  if (getsockname(fd, reinterpret_cast<sockaddr*>(&address), &size) == 0)
    receiver.port_ = ntohs(address.sin_port);
  return receiver;
}

UdpReceiver::UdpReceiver(UdpReceiver&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), port_(other.port_), errors_(other.errors_) {}

UdpReceiver& UdpReceiver::operator=(UdpReceiver&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    port_ = other.port_;
    errors_ = other.errors_;
  }
  return *this;
}

UdpReceiver::~UdpReceiver() {
  if (fd_ >= 0) close(fd_);
}

int UdpReceiver::receive(std::span<uint8_t> buffer) {
  constexpr int kMaxDatagramsPerCall = 64;
  for (int i = 0; i < kMaxDatagramsPerCall; ++i) {
    // MSG_TRUNC makes recv return the datagram's real size, so oversize shows.
    const ssize_t n = recv(fd_, buffer.data(), buffer.size(), MSG_DONTWAIT | MSG_TRUNC);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return 0;
      ++errors_[static_cast<size_t>(UdpError::kReceive)];
      return -1;
    }
    if (static_cast<size_t>(n) > buffer.size()) {
      ++errors_[static_cast<size_t>(UdpError::kOversized)];
      continue;
    }
    return static_cast<int>(n);
  }
  return 0;
}

bool UdpReceiver::wait_readable(int timeout_ms) const {
  pollfd p{fd_, POLLIN, 0};
  return poll(&p, 1, timeout_ms) > 0 && (p.revents & POLLIN) != 0;
}

}  // namespace i2x::io
