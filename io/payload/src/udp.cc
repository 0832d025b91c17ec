#include "i2x/payload/udp.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "i2x/payload/capture.h"

namespace i2x::payload {
namespace {

bool make_address(const std::string& host, uint16_t port, sockaddr_in* addr, std::string* error) {
  *addr = {};
  addr->sin_family = AF_INET;
  addr->sin_port = htons(port);
  if (inet_pton(AF_INET, host.c_str(), &addr->sin_addr) != 1) {
    if (error) *error = "not an IPv4 address: " + host;
    return false;
  }
  return true;
}

std::string errno_text(const char* what) { return std::string(what) + ": " + std::strerror(errno); }

}  // namespace

UdpSocket::~UdpSocket() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpSocket::open_sender(const std::string& host, uint16_t port, std::string* error) {
  sockaddr_in addr;
  if (!make_address(host, port, &addr, error)) return false;
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    if (error) *error = errno_text("socket");
    return false;
  }
  if (::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    if (error) *error = errno_text("connect");
    return false;
  }
  return true;
}

bool UdpSocket::open_receiver(const std::string& host, uint16_t port, std::string* error) {
  sockaddr_in addr;
  if (!make_address(host, port, &addr, error)) return false;
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    if (error) *error = errno_text("socket");
    return false;
  }
  const int one = 1;
  ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    if (error) *error = errno_text("bind");
    return false;
  }
  return true;
}

uint16_t UdpSocket::local_port() const {
  sockaddr_in addr{};
  socklen_t len = sizeof addr;
  if (fd_ < 0 || ::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len) != 0) return 0;
  return ntohs(addr.sin_port);
}

bool UdpSocket::send(std::span<const uint8_t> datagram) {
  const ssize_t n = ::send(fd_, datagram.data(), datagram.size(), MSG_DONTWAIT);
  if (n != static_cast<ssize_t>(datagram.size())) {
    ++counters_.send_failed;
    return false;
  }
  ++counters_.sent;
  if (capture_ != nullptr) capture_->write(datagram);
  return true;
}

size_t UdpSocket::receive(std::span<uint8_t> buffer) {
  // MSG_TRUNC makes recv report the datagram's real length, so an oversized
  // datagram is recognised and dropped instead of read as a cut-off fragment.
  const ssize_t n = ::recv(fd_, buffer.data(), buffer.size(), MSG_DONTWAIT | MSG_TRUNC);
  if (n < 0) {
    if (errno != EAGAIN && errno != EWOULDBLOCK) ++counters_.receive_failed;
    return 0;
  }
  if (static_cast<size_t>(n) > buffer.size()) {
    ++counters_.truncated;
    return 0;
  }
  ++counters_.received;
  const auto size = static_cast<size_t>(n);
  if (capture_ != nullptr) capture_->write(buffer.first(size));
  return size;
}

bool UdpSocket::wait_readable(int timeout_ms) const {
  pollfd p{fd_, POLLIN, 0};
  return ::poll(&p, 1, timeout_ms) > 0 && (p.revents & POLLIN) != 0;
}

}  // namespace i2x::payload
