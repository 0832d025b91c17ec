// One CAN or CAN FD frame as every frame source delivers it, and the interface
// those sources share (SocketCAN, candump-log replay).
#pragma once

#include <array>
#include <cstdint>
#include <span>

namespace i2x::io {

struct CanFrame {
  uint32_t id = 0;  // 11 or 29 bits, flags removed
  bool extended = false;
  bool fd = false;
  bool remote = false;  // RTR: carries no data
  bool error = false;   // a controller error frame; id holds the CAN_ERR_* class bits
  uint8_t length = 0;   // bytes of data in use (0..8 classic, up to 64 FD)
  std::array<uint8_t, 64> data{};
  int64_t timestamp_ns = 0;  // reception time (SO_TIMESTAMP or the log's), wall clock

  std::span<const uint8_t> payload() const { return {data.data(), length}; }
};

enum class ReadStatus : uint8_t {
  kFrame,   // *frame was filled
  kNone,    // nothing available now; try again later
  kEnd,     // the source is exhausted (end of a log)
  kFailed,  // the source broke (socket error); see its counters
};

// Sources never block: read() returns kNone when no frame is ready. Malformed
// input is skipped and counted by the source, never handed on.
class CanFrameSource {
 public:
  virtual ~CanFrameSource() = default;
  virtual ReadStatus read(CanFrame* frame) = 0;
};

// The CAN FD lengths a DLC can express.
constexpr bool is_valid_fd_length(int n) {
  return (n >= 0 && n <= 8) || n == 12 || n == 16 || n == 20 || n == 24 || n == 32 || n == 48 ||
         n == 64;
}

}  // namespace i2x::io
