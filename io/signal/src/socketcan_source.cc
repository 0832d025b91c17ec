#include "i2x/io/socketcan_source.h"

#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace i2x::io {
namespace {

std::string errno_text(const char* what) { return std::string(what) + ": " + std::strerror(errno); }

bool set_option(int fd, int level, int name, const void* value, socklen_t size, const char* what,
                std::string* error) {
  if (setsockopt(fd, level, name, value, size) == 0) return true;
  *error = errno_text(what);
  return false;
}

// Reading more than this many bad datagrams in one call would make read()
// unbounded under a flood; the rest waits for the next call.
constexpr int kMaxDatagramsPerRead = 64;

}  // namespace

const char* to_string(SocketCanError error) {
  switch (error) {
    case SocketCanError::kBadSize:
      return "bad_size";
    case SocketCanError::kBadLength:
      return "bad_length";
    case SocketCanError::kReceive:
      return "receive";
    case SocketCanError::kKernelDropped:
      return "kernel_dropped";
    case SocketCanError::kCount:
      break;
  }
  return "none";
}

std::vector<can_filter> can_filters_for(std::span<const uint32_t> ids) {
  std::vector<can_filter> filters;
  for (uint32_t id : ids) {
    can_filter f{};
    f.can_id = id & CAN_SFF_MASK;
    f.can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    filters.push_back(f);
  }
  return filters;
}

bool from_kernel_frame(std::span<const uint8_t> bytes, CanFrame* out, SocketCanError* error) {
  // canfd_frame and can_frame share the id and length fields' layout.
  canfd_frame k{};
  if (bytes.size() != CAN_MTU && bytes.size() != CANFD_MTU) {
    *error = SocketCanError::kBadSize;
    return false;
  }
  std::memcpy(&k, bytes.data(), bytes.size());
  const bool fd = bytes.size() == CANFD_MTU;
  if (fd ? !is_valid_fd_length(k.len) : k.len > CAN_MAX_DLEN) {
    *error = SocketCanError::kBadLength;
    return false;
  }
  *out = CanFrame{};
  out->error = (k.can_id & CAN_ERR_FLAG) != 0;
  out->extended = !out->error && (k.can_id & CAN_EFF_FLAG) != 0;
  out->remote = !fd && (k.can_id & CAN_RTR_FLAG) != 0;
  out->id = k.can_id & (out->error ? CAN_ERR_MASK : out->extended ? CAN_EFF_MASK : CAN_SFF_MASK);
  out->fd = fd;
  out->length = k.len;
  std::memcpy(out->data.data(), k.data, k.len);
  return true;
}

std::optional<SocketCanSource> SocketCanSource::open(const SocketCanConfig& config,
                                                     std::string* error) {
  const int fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    *error = errno_text("socket(PF_CAN, SOCK_RAW, CAN_RAW)");
    return std::nullopt;
  }
  SocketCanSource source(fd);  // closes fd on every early return
  const unsigned index = if_nametoindex(config.interface.c_str());
  if (index == 0) {
    *error = errno_text(("CAN interface " + config.interface).c_str());
    return std::nullopt;
  }
  const int on = 1;
  if (config.receive_fd &&
      !set_option(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on, "CAN_RAW_FD_FRAMES", error))
    return std::nullopt;
  if (!config.ids.empty()) {
    const std::vector<can_filter> filters = can_filters_for(config.ids);
    if (!set_option(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                    static_cast<socklen_t>(filters.size() * sizeof(can_filter)), "CAN_RAW_FILTER",
                    error))
      return std::nullopt;
  }
  const can_err_mask_t error_mask = config.receive_error_frames ? CAN_ERR_MASK : 0;
  if (!set_option(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &error_mask, sizeof error_mask,
                  "CAN_RAW_ERR_FILTER", error))
    return std::nullopt;
  if (!set_option(fd, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof on, "SO_TIMESTAMP", error))
    return std::nullopt;
  source.kernel_drops_.enable(fd);
  sockaddr_can address{};
  address.can_family = AF_CAN;
  address.can_ifindex = static_cast<int>(index);
  if (bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
    *error = errno_text(("bind to " + config.interface).c_str());
    return std::nullopt;
  }
  return source;
}

std::optional<SocketCanSource> SocketCanSource::adopt(int fd, std::string* error) {
  SocketCanSource source(fd);
  const int on = 1;
  if (!set_option(fd, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof on, "SO_TIMESTAMP", error))
    return std::nullopt;
  source.kernel_drops_.enable(fd);
  return source;
}

SocketCanSource::SocketCanSource(SocketCanSource&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)),
      last_errno_(other.last_errno_),
      kernel_drops_(other.kernel_drops_),
      errors_(other.errors_) {}

SocketCanSource& SocketCanSource::operator=(SocketCanSource&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    last_errno_ = other.last_errno_;
    kernel_drops_ = other.kernel_drops_;
    errors_ = other.errors_;
  }
  return *this;
}

SocketCanSource::~SocketCanSource() {
  if (fd_ >= 0) close(fd_);
}

ReadStatus SocketCanSource::read(CanFrame* frame) {
  for (int attempt = 0; attempt < kMaxDatagramsPerRead; ++attempt) {
    alignas(canfd_frame) std::array<uint8_t, CANFD_MTU + 1> buffer{};  // +1 reveals oversize
    alignas(cmsghdr)
        std::array<char, CMSG_SPACE(sizeof(timeval)) + KernelDropCounter::kControlBytes>
            control{};
    iovec iov{buffer.data(), buffer.size()};
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control.data();
    msg.msg_controllen = control.size();
    const ssize_t n = recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return ReadStatus::kNone;
      last_errno_ = errno;
      ++errors_[static_cast<size_t>(SocketCanError::kReceive)];
      return ReadStatus::kFailed;
    }
    errors_[static_cast<size_t>(SocketCanError::kKernelDropped)] +=
        kernel_drops_.take_new_drops(msg);
    SocketCanError error = SocketCanError::kCount;
    const size_t size = (msg.msg_flags & MSG_TRUNC) ? buffer.size() : static_cast<size_t>(n);
    if (!from_kernel_frame({buffer.data(), size}, frame, &error)) {
      ++errors_[static_cast<size_t>(error)];
      continue;
    }
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMP) {
        timeval tv{};
        std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
        frame->timestamp_ns = static_cast<int64_t>(tv.tv_sec) * 1'000'000'000 +
                              static_cast<int64_t>(tv.tv_usec) * 1000;
      }
    }
    return ReadStatus::kFrame;
  }
  return ReadStatus::kNone;
}

bool SocketCanSource::wait_readable(int timeout_ms) const {
  pollfd p{fd_, POLLIN, 0};
  return poll(&p, 1, timeout_ms) > 0 && (p.revents & POLLIN) != 0;
}

}  // namespace i2x::io
