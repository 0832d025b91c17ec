// A controller's CAN traffic on the recording's own clock: frames decoded into
// a SignalTracker up to the cycle's time and stamped with their own times, so
// a replay as fast as possible sees exactly what the RSU saw live. The source
// is a candump log (`i2x-rsu replay`) or SocketCAN whose frames carry kernel
// receive times (`i2x-rsu live --recording-clock`). Inputs stamped on arrival
// instead are CanSignalInput (signal_inputs.h). Owns its codec and tracker:
// nothing else reads them. Allocation-free after construction.
#pragma once

#include <cstdint>

#include "i2x/io/can_frame.h"
#include "i2x/io/signal_can_codec.h"
#include "i2x/io/signal_tracker.h"

namespace i2x::io {

struct CanFeedCounters {
  uint64_t frames = 0;
  uint64_t group_updates = 0;
  uint64_t heartbeats = 0;
  uint64_t stale_updates = 0;  // older than what the tracker holds
};

// One frame decoded into the tracker, stamped `stamp_ns`: what every CAN input
// does with a frame, whichever clock it keeps. Returns the groups accepted.
int feed_can_frame(const CanFrame& frame, int64_t stamp_ns, SignalCanCodec& codec,
                   SignalTracker& tracker, CanDecodeResult* scratch, CanFeedCounters* counters);

class CanLogTimeInput {
 public:
  CanLogTimeInput(CanFrameSource* source, SignalCanCodec codec, SignalTrackerConfig tracker = {});

  // Feeds every frame stamped at or before `time_ns` (a frame stamped later is
  // held for the next call), at most max_frames_per_poll of them. Returns
  // false once the source has ended or failed and nothing is pending.
  bool poll_until(int64_t time_ns);
  void snapshot(int64_t now_ns, SignalSnapshot* out) const { tracker_.snapshot(now_ns, out); }

  const SignalCanCodec& codec() const { return codec_; }
  const CanFeedCounters& counters() const { return counters_; }

  // A log's frames between two cycles are a few dozen; a first poll after a
  // long head start may find more, which the next polls take in order.
  static constexpr int kMaxFramesPerPoll = 4096;

 private:
  CanFrameSource* source_;
  SignalCanCodec codec_;
  SignalTracker tracker_;
  CanFrame pending_;
  bool has_pending_ = false;
  bool ended_ = false;
  CanDecodeResult decoded_;
  CanFeedCounters counters_;
};

}  // namespace i2x::io
