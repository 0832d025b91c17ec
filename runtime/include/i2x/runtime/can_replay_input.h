// A recorded controller log replayed in the log's own time: frames decoded with
// the DBC codec into the SignalTracker up to the cycle's time, stamped with
// their recorded times, so a replay as fast as possible sees exactly what the
// RSU saw live. (Live inputs, stamped on arrival, are io::CanSignalInput.)
// Allocation-free after construction.
#pragma once

#include <cstdint>

#include "i2x/io/can_frame.h"
#include "i2x/io/signal_can_codec.h"
#include "i2x/io/signal_tracker.h"

namespace i2x::runtime {

struct CanReplayCounters {
  uint64_t frames = 0;
  uint64_t group_updates = 0;
  uint64_t heartbeats = 0;
  uint64_t stale_updates = 0;  // older than what the tracker holds
};

class CanReplayInput {
 public:
  CanReplayInput(io::CanFrameSource* source, io::SignalCanCodec codec,
                 io::SignalTrackerConfig tracker = {});

  // Feeds every frame stamped at or before `time_ns` (a frame stamped later is
  // held for the next call). A live source stamps with the receive time, so
  // "now" takes everything that has arrived. Returns false once the source
  // has ended or failed and nothing is pending.
  bool poll_until(int64_t time_ns);
  void snapshot(int64_t now_ns, io::SignalSnapshot* out) const { tracker_.snapshot(now_ns, out); }

  const io::SignalCanCodec& codec() const { return codec_; }
  const CanReplayCounters& counters() const { return counters_; }

 private:
  void feed(const io::CanFrame& frame);

  io::CanFrameSource* source_;
  io::SignalCanCodec codec_;
  io::SignalTracker tracker_;
  io::CanFrame pending_;
  bool has_pending_ = false;
  bool ended_ = false;
  io::CanDecodeResult decoded_;
  CanReplayCounters counters_;
};

}  // namespace i2x::runtime
