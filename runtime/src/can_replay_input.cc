#include "i2x/runtime/can_replay_input.h"

#include <utility>

namespace i2x::runtime {

CanReplayInput::CanReplayInput(io::CanFrameSource* source, io::SignalCanCodec codec,
                               io::SignalTrackerConfig tracker)
    : source_(source), codec_(std::move(codec)), tracker_(tracker) {}

bool CanReplayInput::poll_until(int64_t time_ns) {
  if (has_pending_) {
    if (pending_.timestamp_ns > time_ns) return true;
    feed(pending_);
    has_pending_ = false;
  }
  while (!ended_) {
    io::CanFrame frame;
    const io::ReadStatus status = source_->read(&frame);
    if (status == io::ReadStatus::kNone) return true;
    if (status != io::ReadStatus::kFrame) {
      ended_ = true;
      break;
    }
    if (frame.timestamp_ns > time_ns) {
      pending_ = frame;
      has_pending_ = true;
      return true;
    }
    feed(frame);
  }
  return false;
}

void CanReplayInput::feed(const io::CanFrame& frame) {
  ++counters_.frames;
  codec_.decode(frame, frame.timestamp_ns, &decoded_);
  if (decoded_.has_heartbeat) {
    tracker_.heartbeat(frame.timestamp_ns);
    ++counters_.heartbeats;
  }
  for (int i = 0; i < decoded_.group_count; ++i) {
    if (tracker_.update(decoded_.groups[static_cast<size_t>(i)])) {
      ++counters_.group_updates;
    } else {
      ++counters_.stale_updates;
    }
  }
}

}  // namespace i2x::runtime
