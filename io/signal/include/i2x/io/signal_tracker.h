// Holds the newest accepted state of every signal group and turns it into a
// SignalSnapshot for any moment: remaining times count down between updates,
// and data older than the silence timeout becomes "unknown" rather than a
// guess. The tracker never invents a colour (no phase-sequence extrapolation).
#pragma once

#include <array>
#include <cstdint>

#include "i2x/io/signal_snapshot.h"

namespace i2x::io {

struct SignalTrackerConfig {
  // CTI 4501 expects SPaT at 10 Hz; three missed updates mean the controller is gone.
  int64_t silence_timeout_ns = 300'000'000;
};

class SignalTracker {
 public:
  explicit SignalTracker(SignalTrackerConfig config = {}) : config_(config) {}

  // Accepts `state` (its updated_ns is the time it describes). Returns false and
  // changes nothing for a group id outside 1..kMaxSignalGroups or an update
  // older than the one held.
  bool update(const SignalGroupState& state);
  // The controller is alive (a valid heartbeat) even if no group changed.
  void heartbeat(int64_t time_ns);

  void snapshot(int64_t now_ns, SignalSnapshot* out) const;
  SignalSnapshot snapshot(int64_t now_ns) const {
    SignalSnapshot s;
    snapshot(now_ns, &s);
    return s;
  }

  const SignalTrackerConfig& config() const { return config_; }

 private:
  SignalTrackerConfig config_;
  std::array<SignalGroupState, kMaxSignalGroups> groups_{};
  int64_t last_alive_ns_ = 0;
  bool ever_alive_ = false;
};

}  // namespace i2x::io
