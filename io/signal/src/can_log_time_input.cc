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

void CanLogTimeInput::feed(const CanFrame& frame) {
  if (fed_any_ && frame.timestamp_ns < last_fed_ns_) {
    ++counters_.time_backwards;
    return;
  }
  fed_any_ = true;
  last_fed_ns_ = frame.timestamp_ns;
  feed_can_frame(frame, frame.timestamp_ns, codec_, tracker_, &decoded_, &counters_);
}

CanLogTimeInput::Next CanLogTimeInput::next(int64_t time_ns, int* reads, CanFrame* frame) {
  for (;;) {
    if (!has_pending_) {
      if (has_lookahead_) {
        pending_ = lookahead_;
        has_lookahead_ = false;
        pending_confirmed_ = false;
      } else {
        if (ended_) return Next::kEnd;
        if (*reads >= kMaxFramesPerPoll) return Next::kNone;
        ++*reads;
        const ReadStatus status = source_->read(&pending_);
        if (status == ReadStatus::kNone) return Next::kNone;
        if (status != ReadStatus::kFrame) {
          ended_ = true;
          return Next::kEnd;
        }
        pending_confirmed_ = false;
      }
      has_pending_ = true;
    }
    // Subtraction in unsigned: both times come from a file.
    const bool far = pending_.timestamp_ns > time_ns &&
                     static_cast<uint64_t>(pending_.timestamp_ns) - static_cast<uint64_t>(time_ns) >
                         static_cast<uint64_t>(kMaxJumpNs);
    if (!far || pending_confirmed_ || ended_) {
      *frame = pending_;
      return Next::kFrame;
    }
    // Far ahead: the frame after it decides.
    if (*reads >= kMaxFramesPerPoll) return Next::kNone;
    ++*reads;
    const ReadStatus status = source_->read(&lookahead_);
    if (status == ReadStatus::kNone) return Next::kNone;  // live: nothing to compare yet
    if (status != ReadStatus::kFrame) {
      ended_ = true;
      *frame = pending_;
      return Next::kFrame;
    }
    if (lookahead_.timestamp_ns < pending_.timestamp_ns) {
      ++counters_.time_jumps;  // the log went on from before it: it was corrupt
      pending_ = lookahead_;
      continue;
    }
    has_lookahead_ = true;
    pending_confirmed_ = true;
  }
}

bool CanLogTimeInput::poll_until(int64_t time_ns) {
  int reads = 0;
  CanFrame frame;
  for (;;) {
    const Next n = next(time_ns, &reads, &frame);
    if (n == Next::kEnd) return false;
    if (n == Next::kNone) {
      if (reads >= kMaxFramesPerPoll) ++counters_.polls_over_budget;
      return true;
    }
    if (frame.timestamp_ns > time_ns) return true;  // held for a later cycle
    has_pending_ = false;
    feed(frame);
  }
}

}  // namespace i2x::io
