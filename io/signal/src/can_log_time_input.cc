#include "i2x/io/can_log_time_input.h"

#include <utility>

namespace i2x::io {

int feed_can_frame(const CanFrame& frame, int64_t stamp_ns, SignalCanCodec& codec,
                   SignalTracker& tracker, CanDecodeResult* scratch, CanFeedCounters* counters) {
  ++counters->frames;
  codec.decode(frame, stamp_ns, scratch);
  if (scratch->has_heartbeat) {
    tracker.heartbeat(stamp_ns);
    ++counters->heartbeats;
  }
  int accepted = 0;
  for (int i = 0; i < scratch->group_count; ++i) {
    if (tracker.update(scratch->groups[static_cast<size_t>(i)])) {
      ++counters->group_updates;
      ++accepted;
    } else {
      ++counters->stale_updates;
    }
  }
  return accepted;
}

CanLogTimeInput::CanLogTimeInput(CanFrameSource* source, SignalCanCodec codec,
                                 SignalTrackerConfig tracker)
    : source_(source), codec_(std::move(codec)), tracker_(tracker) {}

bool CanLogTimeInput::poll_until(int64_t time_ns) {
  if (has_pending_) {
    if (pending_.timestamp_ns > time_ns) return true;
    feed_can_frame(pending_, pending_.timestamp_ns, codec_, tracker_, &decoded_, &counters_);
    has_pending_ = false;
  }
  for (int taken = 0; !ended_ && taken < kMaxFramesPerPoll; ++taken) {
    CanFrame frame;
    const ReadStatus status = source_->read(&frame);
    if (status == ReadStatus::kNone) return true;
    if (status != ReadStatus::kFrame) {
      ended_ = true;
      break;
    }
    if (frame.timestamp_ns > time_ns) {
      pending_ = frame;
      has_pending_ = true;
      return true;
    }
    feed_can_frame(frame, frame.timestamp_ns, codec_, tracker_, &decoded_, &counters_);
  }
  return !ended_;
}

}  // namespace i2x::io
