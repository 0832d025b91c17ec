// candump log files (`candump -l`, `candump -L`): the line parser and a replay
// source that plays a log back either at its original pace or as fast as the
// reader asks. Classic `id#data`, remote `id#R`, FD `id##<flags><data>` and
// error frames (8-digit ids with CAN_ERR_FLAG) are understood.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>

#include "i2x/io/can_frame.h"

namespace i2x::io {

enum class CandumpError : uint8_t {
  kSyntax,  // not "(time) interface frame"
  kBadTimestamp,
  kBadId,      // not 3 or 8 hex digits, or above the id range
  kBadData,    // odd or non-hex digits
  kBadLength,  // more than 8 (classic) / 64 bytes, or not an FD length
  kCount,
};
const char* to_string(CandumpError error);

// One log line into *frame (timestamp_ns = the log's wall-clock time).
// Allocation-free; on failure *error says why and *frame is unspecified.
bool parse_candump_line(std::string_view line, CanFrame* frame, CandumpError* error);

enum class ReplayPacing : uint8_t {
  kAsFastAsPossible,
  kOriginalTiming,  // frame k is due (t_k - t_0) after the first read
};

// Monotonic nanoseconds; injectable so pacing is testable without sleeping.
using MonotonicClock = std::function<int64_t()>;
int64_t monotonic_now_ns();

class CandumpReplaySource : public CanFrameSource {
 public:
  // Reads the whole log at start-up; replay then touches no file and no heap.
  static std::optional<CandumpReplaySource> open(const std::string& path, ReplayPacing pacing,
                                                 std::string* error,
                                                 MonotonicClock clock = monotonic_now_ns);
  CandumpReplaySource(std::string text, ReplayPacing pacing,
                      MonotonicClock clock = monotonic_now_ns);

  // Skips (and counts) bad lines; kNone while the next frame is not yet due.
  ReadStatus read(CanFrame* frame) override;

  uint64_t count(CandumpError error) const { return errors_[static_cast<size_t>(error)]; }
  uint64_t frames() const { return frames_; }
  // 1-based number of the line read last, for error messages.
  uint64_t line_number() const { return line_number_; }

 private:
  bool next_frame(CanFrame* frame);

  std::string text_;
  size_t position_ = 0;
  ReplayPacing pacing_;
  MonotonicClock clock_;
  bool started_ = false;
  int64_t first_log_ns_ = 0;
  int64_t first_clock_ns_ = 0;
  bool has_pending_ = false;
  CanFrame pending_;
  uint64_t line_number_ = 0;
  uint64_t frames_ = 0;
  std::array<uint64_t, static_cast<size_t>(CandumpError::kCount)> errors_{};
};

}  // namespace i2x::io
