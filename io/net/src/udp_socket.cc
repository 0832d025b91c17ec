#include "i2x/io/udp_socket.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <utility>

namespace i2x::io {
namespace {

std::string errno_text(const std::string& what) { return what + ": " + std::strerror(errno); }

int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

DrainTimer::DrainTimer(const DrainBudget& budget) : budget_(budget), start_ns_(monotonic_ns()) {}

bool DrainTimer::expired(int reads) const {
  return reads >= budget_.max_reads || monotonic_ns() - start_ns_ > budget_.time_ns;
}

UdpSocket::~UdpSocket() {
  if (fd_ >= 0) ::close(fd_);
}

UdpSocket::UdpSocket(UdpSocket&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)),
      kernel_drops_(other.kernel_drops_),
      counters_(other.counters_) {}

UdpSocket& UdpSocket::operator=(UdpSocket&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    kernel_drops_ = other.kernel_drops_;
    counters_ = other.counters_;
  }
  return *this;
}

bool UdpSocket::open(const std::string& host, uint16_t port, bool bind_here, std::string* error) {
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(port);
  if (inet_pton(AF_INET, host.c_str(), &addr.sin_addr) != 1) {
    if (error) *error = "not an IPv4 address: " + host;
    return false;
  }
  if (fd_ >= 0) ::close(fd_);
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    if (error) *error = errno_text("socket(AF_INET, SOCK_DGRAM)");
    return false;
  }
  const std::string where = host + ":" + std::to_string(port);
  kernel_drops_ = KernelDropCounter{};
  if (bind_here) {
    const int one = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    kernel_drops_.enable(fd_);
    // Room for what arrives between two cycles under a flood (the kernel caps
    // it at net.core.rmem_max, 208 KiB by default: raise that on an RSU).
    set_receive_buffer(kReceiveBufferBytes);
    if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
      if (error) *error = errno_text("bind " + where);
      ::close(std::exchange(fd_, -1));
      return false;
    }
  } else if (::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    if (error) *error = errno_text("connect " + where);
    ::close(std::exchange(fd_, -1));
    return false;
  }
  return true;
}

bool UdpSocket::open_sender(const std::string& host, uint16_t port, std::string* error) {
  return open(host, port, /*bind_here=*/false, error);
}

bool UdpSocket::open_receiver(const std::string& host, uint16_t port, std::string* error) {
  return open(host, port, /*bind_here=*/true, error);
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
  return true;
}

UdpRead UdpSocket::read(std::span<uint8_t> buffer, size_t* size) {
  *size = 0;
  iovec iov{buffer.data(), buffer.size()};
  alignas(cmsghdr) char control[KernelDropCounter::kControlBytes];
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control;
  msg.msg_controllen = sizeof control;
  // MSG_TRUNC makes recvmsg report the datagram's real length, so an oversized
  // datagram is recognised and dropped instead of read as a cut-off message.
  const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT | MSG_TRUNC);
  if (n < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return UdpRead::kNone;
    ++counters_.receive_failed;
    return UdpRead::kFailed;
  }
  counters_.kernel_dropped += kernel_drops_.take_new_drops(msg);
  if (static_cast<size_t>(n) > buffer.size()) {
    ++counters_.oversized;
    return UdpRead::kOversized;
  }
  ++counters_.received;
  *size = static_cast<size_t>(n);
  return UdpRead::kDatagram;
}

size_t UdpSocket::receive(std::span<uint8_t> buffer) {
  for (int skipped = 0; skipped <= kMaxSkippedPerReceive; ++skipped) {
    size_t n = 0;
    const UdpRead r = read(buffer, &n);
    if (r == UdpRead::kNone || r == UdpRead::kFailed) return 0;
    if (r == UdpRead::kOversized) continue;
    if (n > 0) return n;
    // An empty datagram is no message; returning 0 would also mean "none
    // waiting" and end the caller's read with real datagrams still queued.
    ++counters_.empty;
  }
  return 0;
}

bool UdpSocket::set_receive_buffer(int bytes) {
  return fd_ >= 0 && ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &bytes, sizeof bytes) == 0;
}

bool UdpSocket::wait_readable(int timeout_ms) const {
  pollfd p{fd_, POLLIN, 0};
  return ::poll(&p, 1, timeout_ms) > 0 && (p.revents & POLLIN) != 0;
}

}  // namespace i2x::io
