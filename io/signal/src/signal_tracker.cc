#include "i2x/io/signal_tracker.h"

#include <algorithm>
#include <cstdint>

namespace i2x::io {
namespace {

float count_down(float remaining_s, float elapsed_s) {
  if (remaining_s < 0.0f) return remaining_s;  // unknown stays unknown
  return std::max(0.0f, remaining_s - elapsed_s);
}

// now - then, at least 0, saturated: times come from outside (a recording's
// clock, a feed) and a corrupt one must not overflow the subtraction.
int64_t age_ns(int64_t now_ns, int64_t then_ns) {
  int64_t age = 0;
  if (__builtin_sub_overflow(now_ns, then_ns, &age)) return now_ns > then_ns ? INT64_MAX : 0;
  return std::max<int64_t>(0, age);
}

}  // namespace

bool SignalTracker::update(const SignalGroupState& state) {
  if (state.group_id < 1 || state.group_id > kMaxSignalGroups) return false;
  SignalGroupState& held = groups_[state.group_id - 1];
  if (held.group_id != 0 && state.updated_ns < held.updated_ns) return false;
  held = state;
  heartbeat(state.updated_ns);
  return true;
}

void SignalTracker::heartbeat(int64_t time_ns) {
  if (!ever_alive_ || time_ns > last_alive_ns_) last_alive_ns_ = time_ns;
  ever_alive_ = true;
}

void SignalTracker::snapshot(int64_t now_ns, SignalSnapshot* out) const {
  out->time_ns = now_ns;
  out->age_ns = ever_alive_ ? age_ns(now_ns, last_alive_ns_) : -1;
  out->controller_stale = !ever_alive_ || out->age_ns > config_.silence_timeout_ns;
  for (size_t i = 0; i < groups_.size(); ++i) {
    const SignalGroupState& held = groups_[i];
    SignalGroupState& g = out->groups[i];
    g = held;
    if (held.group_id == 0) continue;
    const int64_t age = age_ns(now_ns, held.updated_ns);
    if (age > config_.silence_timeout_ns) {
      // Too old to stand for the present: say so instead of repeating it.
      g.event_state = EventState::kUnavailable;
      g.color = SignalColor::kUnknown;
      g.likely_end_s = g.min_end_s = g.max_end_s = -1.0f;
      continue;
    }
    const float elapsed_s = static_cast<float>(age) * 1e-9f;
    g.likely_end_s = count_down(held.likely_end_s, elapsed_s);
    g.min_end_s = count_down(held.min_end_s, elapsed_s);
    g.max_end_s = count_down(held.max_end_s, elapsed_s);
  }
}

}  // namespace i2x::io
