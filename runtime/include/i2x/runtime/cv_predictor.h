// Constant-velocity baseline: the predictor the runtime falls back to when the
// model would miss its deadline, and the baseline every evaluation reports.
#pragma once

#include <span>

namespace i2x::runtime {

struct Vec2 {
  float x = 0.0f;
  float y = 0.0f;
};

// One history step of one agent as the track table holds it. `valid` is false
// for a drop-out; invalid steps are never read for their values.
struct HistoryStep {
  Vec2 position;
  Vec2 velocity;
  bool valid = false;
};

// The velocity to extrapolate: the newest valid step's own velocity when the
// tracker reports one (non-zero or the agent is known to stand), else the
// finite difference between the two newest valid steps divided by their time
// gap. Returns false when no step is valid (nothing to extrapolate from).
bool cv_velocity(std::span<const HistoryStep> history, float dt_s, Vec2* velocity);

// Writes future[i] = last + velocity * dt_s * (i + 1) for every step.
void cv_extrapolate(Vec2 last, Vec2 velocity, float dt_s, std::span<Vec2> future);

// Fills `future` from the history (oldest first, newest last). Returns false and
// leaves `future` untouched when the history has no valid step.
bool cv_predict(std::span<const HistoryStep> history, float dt_s, std::span<Vec2> future);

}  // namespace i2x::runtime
