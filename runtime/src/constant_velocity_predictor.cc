#include <algorithm>

#include "i2x/runtime/predictor.h"

namespace i2x::runtime {

ConstantVelocityPredictor::ConstantVelocityPredictor(int history_steps, int future_steps,
                                                     float dt_s)
    : future_steps_(std::clamp(future_steps, 1, payload::kMaxFutureSteps)),
      dt_s_(dt_s),
      steps_(static_cast<size_t>(std::max(history_steps, 1))),
      motion_(static_cast<size_t>(std::max(history_steps, 1))),
      future_(static_cast<size_t>(future_steps_)) {}

bool ConstantVelocityPredictor::predict(const PredictionRequest& request,
                                        std::span<payload::AgentPrediction> out,
                                        std::span<float> scene_probabilities) {
  for (size_t i = 0; i < request.slots.size() && i < out.size(); ++i) {
    request.tracks->history(request.slots[i], steps_);
    for (size_t t = 0; t < steps_.size(); ++t) motion_[t] = steps_[t].motion;
    payload::ModePrediction& mode = out[i].modes[0];
    mode.probability = 1.0f;
    // The cycle only asks for agents with a valid step in their window.
    if (!cv_predict(motion_, dt_s_, future_)) return false;
    for (size_t t = 0; t < future_.size(); ++t) mode.points[t] = {future_[t].x, future_[t].y};
  }
  if (!scene_probabilities.empty()) scene_probabilities[0] = 1.0f;
  return true;
}

}  // namespace i2x::runtime
