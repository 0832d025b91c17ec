// A SocketCAN raw socket as a CanFrameSource: id filters from the DBC, error
// frames, CAN FD, kernel receive timestamps (SO_TIMESTAMP), never blocking.
#pragma once

#include <linux/can.h>

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "i2x/io/can_frame.h"
#include "i2x/io/kernel_drops.h"

namespace i2x::io {

struct SocketCanConfig {
  std::string interface = "can0";
  std::vector<uint32_t> ids;  // 11-bit ids to receive; empty = all
  bool receive_fd = true;
  bool receive_error_frames = true;
};

enum class SocketCanError : uint8_t {
  kBadSize,    // a datagram that is neither CAN_MTU nor CANFD_MTU
  kBadLength,  // a length field the frame type cannot carry
  kReceive,    // recvmsg failed (not EAGAIN)
  // Frames the kernel dropped for a full receive buffer before we read them
  // (SO_RXQ_OVFL; known when the next frame after the drops is read).
  kKernelDropped,
  kCount,
};
const char* to_string(SocketCanError error);

// Exact-match filters that let neither extended nor remote frames alias an id.
std::vector<can_filter> can_filters_for(std::span<const uint32_t> ids);
// A kernel can_frame / canfd_frame (by its size) into *out. False on a size or
// length the kernel would never produce.
bool from_kernel_frame(std::span<const uint8_t> bytes, CanFrame* out, SocketCanError* error);

class SocketCanSource : public CanFrameSource {
 public:
  // socket(PF_CAN, SOCK_RAW), options, bind. Fails with a readable error
  // (e.g. no AF_CAN in this kernel, no such interface).
  static std::optional<SocketCanSource> open(const SocketCanConfig& config, std::string* error);
  // Takes ownership of an already bound datagram socket and enables
  // SO_TIMESTAMP and SO_RXQ_OVFL on it (tests feed kernel frame structs
  // through a socketpair, or a UDP socket to see the kernel drop them).
  static std::optional<SocketCanSource> adopt(int fd, std::string* error);

  SocketCanSource(SocketCanSource&& other) noexcept;
  SocketCanSource& operator=(SocketCanSource&& other) noexcept;
  SocketCanSource(const SocketCanSource&) = delete;
  SocketCanSource& operator=(const SocketCanSource&) = delete;
  ~SocketCanSource() override;

  // Non-blocking; malformed datagrams are counted and skipped (bounded per call).
  ReadStatus read(CanFrame* frame) override;
  // poll() for input up to timeout_ms (0: just look). For the outer loop that
  // sleeps between cycles; the cycle itself only calls read().
  bool wait_readable(int timeout_ms) const;

  int fd() const { return fd_; }
  uint64_t count(SocketCanError error) const { return errors_[static_cast<size_t>(error)]; }
  int last_errno() const { return last_errno_; }
  // Whether the kernel reports its drops (SO_RXQ_OVFL); false: kKernelDropped stays 0.
  bool counts_kernel_drops() const { return kernel_drops_.enabled(); }

 private:
  explicit SocketCanSource(int fd) : fd_(fd) {}

  int fd_ = -1;
  int last_errno_ = 0;
  KernelDropCounter kernel_drops_;
  std::array<uint64_t, static_cast<size_t>(SocketCanError::kCount)> errors_{};
};

}  // namespace i2x::io
