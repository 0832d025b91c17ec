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
  // CanLogTimeInput only: frames whose time cannot be the log's.
  uint64_t time_backwards = 0;     // stamped before a frame already fed: skipped
  uint64_t time_jumps = 0;         // far ahead of the frames after it: skipped
  uint64_t polls_over_budget = 0;  // kMaxFramesPerPoll reached, the rest left for later
};

// One frame decoded into the tracker, stamped `stamp_ns`: what every CAN input
// does with a frame, whichever clock it keeps. Returns the groups accepted.
int feed_can_frame(const CanFrame& frame, int64_t stamp_ns, SignalCanCodec& codec,
                   SignalTracker& tracker, CanDecodeResult* scratch, CanFeedCounters* counters);

class CanLogTimeInput {
 public:
  CanLogTimeInput(CanFrameSource* source, SignalCanCodec codec, SignalTrackerConfig tracker = {});

  // Feeds every frame stamped at or before `time_ns` (a frame stamped later is
  // held for the next call), at most kMaxFramesPerPoll of them. Returns
  // false once the source has ended or failed and nothing is pending.
  //
  // A log's time only goes forward. A frame stamped before one already fed is
  // skipped (time_backwards). A frame more than kMaxJumpNs after the cycle's
  // time is held only while the frame after it agrees: when the next frame
  // goes back before it, the far one was corrupt and is skipped (time_jumps),
  // so one bad line never holds back the rest of the log.
  bool poll_until(int64_t time_ns);
  void snapshot(int64_t now_ns, SignalSnapshot* out) const { tracker_.snapshot(now_ns, out); }

  const SignalCanCodec& codec() const { return codec_; }
  const CanFeedCounters& counters() const { return counters_; }

  // A log's frames between two cycles are a few dozen, a bus at full load
  // ~800; a log flooded beyond any bus rate may hold far more, and every one
  // is read (in replay a cycle has no deadline; live, the kernel's receive
  // buffer bounds what can wait). The bound keeps the loop finite.
  static constexpr int kMaxFramesPerPoll = 1 << 20;
  // Further ahead of the cycle than this, a frame must be confirmed by the
  // next one (a controller silent this long is stale many times over).
  static constexpr int64_t kMaxJumpNs = 10'000'000'000;

 private:
  enum class Next : uint8_t { kFrame, kNone, kEnd };
  // The next frame to consider (the held one first), far jumps resolved.
  Next next(int64_t time_ns, int* reads, CanFrame* frame);
  void feed(const CanFrame& frame);

  CanFrameSource* source_;
  SignalCanCodec codec_;
  SignalTracker tracker_;
  CanFrame pending_, lookahead_;
  bool has_pending_ = false, has_lookahead_ = false;
  bool pending_confirmed_ = false;  // the frame after the held one agrees with it
  bool ended_ = false;
  bool fed_any_ = false;
  int64_t last_fed_ns_ = 0;
  CanDecodeResult decoded_;
  CanFeedCounters counters_;
};

}  // namespace i2x::io
