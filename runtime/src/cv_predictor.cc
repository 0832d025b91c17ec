#include "i2x/runtime/cv_predictor.h"

#include <cmath>

namespace i2x::runtime {
namespace {

// Newest valid index at or before `from`, or -1.
int newest_valid(std::span<const HistoryStep> history, int from) {
  for (int i = from; i >= 0; --i) {
    if (history[static_cast<size_t>(i)].valid) return i;
  }
  return -1;
}

bool finite(Vec2 v) { return std::isfinite(v.x) && std::isfinite(v.y); }

}  // namespace

bool cv_velocity(std::span<const HistoryStep> history, float dt_s, Vec2* velocity) {
  const int last = newest_valid(history, static_cast<int>(history.size()) - 1);
  if (last < 0) return false;
  const HistoryStep& newest = history[static_cast<size_t>(last)];
  if (finite(newest.velocity) && (newest.velocity.x != 0.0f || newest.velocity.y != 0.0f)) {
    *velocity = newest.velocity;
    return true;
  }
  const int before = newest_valid(history, last - 1);
  if (before < 0 || dt_s <= 0.0f) {
    *velocity = finite(newest.velocity) ? newest.velocity : Vec2{};
    return true;
  }
  const HistoryStep& older = history[static_cast<size_t>(before)];
  const float gap_s = static_cast<float>(last - before) * dt_s;
  *velocity = {(newest.position.x - older.position.x) / gap_s,
               (newest.position.y - older.position.y) / gap_s};
  return true;
}

void cv_extrapolate(Vec2 last, Vec2 velocity, float dt_s, std::span<Vec2> future) {
  for (size_t i = 0; i < future.size(); ++i) {
    const float t = dt_s * static_cast<float>(i + 1);
    future[i] = {last.x + velocity.x * t, last.y + velocity.y * t};
  }
}

bool cv_predict(std::span<const HistoryStep> history, float dt_s, std::span<Vec2> future) {
  Vec2 velocity;
  if (!cv_velocity(history, dt_s, &velocity)) return false;
  const int last = newest_valid(history, static_cast<int>(history.size()) - 1);
  // A stale newest step is extrapolated from its own time, so the prediction
  // still starts at "now" for the agent's last known motion.
  const int steps_since = static_cast<int>(history.size()) - 1 - last;
  Vec2 now = history[static_cast<size_t>(last)].position;
  now.x += velocity.x * dt_s * static_cast<float>(steps_since);
  now.y += velocity.y * dt_s * static_cast<float>(steps_since);
  cv_extrapolate(now, velocity, dt_s, future);
  return true;
}

}  // namespace i2x::runtime
