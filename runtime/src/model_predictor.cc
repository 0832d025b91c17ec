#include "i2x/runtime/model_predictor.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <new>

#include "i2x/runtime/cv_predictor.h"

namespace i2x::runtime {

int choose_bucket(std::span<const int> sizes, int agents) {
  if (sizes.empty()) return -1;
  for (size_t i = 0; i < sizes.size(); ++i) {
    if (sizes[i] >= agents) return static_cast<int>(i);
  }
  return static_cast<int>(sizes.size()) - 1;
}

ScratchWorkspace::ScratchWorkspace(size_t bytes, size_t alignment)
    : bytes_(static_cast<unsigned char*>(::operator new[](bytes, std::align_val_t{alignment})),
             Release{alignment}),
      size_(bytes) {}

void ScratchWorkspace::Release::operator()(unsigned char* p) const {
  ::operator delete[](p, std::align_val_t{alignment});
}

ModelPredictorCore::ModelPredictorCore(SceneBuilder* builder, SignalHeadStates* heads,
                                       int table_capacity, int max_rows, int num_modes,
                                       int future_steps, float dt_s)
    : builder_(builder),
      heads_(heads),
      max_rows_(max_rows),
      k_(std::min(num_modes, payload::kMaxModes)),
      t_f_(std::min(future_steps, payload::kMaxFutureSteps)),
      dt_s_(dt_s) {
  const auto n = static_cast<size_t>(max_rows);
  const auto k = static_cast<size_t>(num_modes);
  const auto t = static_cast<size_t>(future_steps);
  traj_map_.assign(n * k * t * 2, 0.0f);
  traj_local_.assign(n * k * t * 2, 0.0f);
  agent_probs_.assign(n * k, 0.0f);
  scene_probs_.assign(k, 0.0f);
  mode_order_.assign(k, 0);
  request_index_of_slot_.assign(static_cast<size_t>(std::max(table_capacity, 1)), -1);
  const auto h = static_cast<size_t>(std::max(builder->card().sizes.t_h, 1));
  steps_.resize(h);
  motion_.resize(h);
  future_.resize(static_cast<size_t>(t_f_));
}

int ModelPredictorCore::prepare(const PredictionRequest& request) {
  std::span<const HeadLight> lights = fixed_lights_;
  if (!use_fixed_lights_ && heads_ && request.signals) {
    heads_->update(*request.signals);
    lights = heads_->lights();
  }
  const int rows = row_hold_ >= 0 ? std::min(row_hold_, max_rows_) : max_rows_;
  frame_ = builder_->build_frame(*request.tracks, lights, rows);
  counters_.agents_cut += static_cast<uint64_t>(frame_.cut);
  if (frame_.agents == 0) ++counters_.declined_no_agents;
  return frame_.agents;
}

void ModelPredictorCore::decode(const PredictionRequest& request,
                                std::span<payload::AgentPrediction> out,
                                std::span<float> scene_probabilities) {
  const size_t n_req = std::min(request.slots.size(), out.size());
  for (size_t i = 0; i < n_req; ++i) {
    const auto slot = static_cast<size_t>(request.slots[i]);
    if (slot < request_index_of_slot_.size()) request_index_of_slot_[slot] = static_cast<int>(i);
  }
  // Joint scenes in descending scene probability (stable: ties keep the graph's order).
  std::array<int, payload::kMaxModes> order{};
  for (int m = 0; m < k_; ++m) order[static_cast<size_t>(m)] = m;
  // Insertion sort: stable, and std::stable_sort may take a heap buffer.
  for (int m = 1; m < k_; ++m) {
    const int v = order[static_cast<size_t>(m)];
    int p = m;
    while (p > 0 && scene_probs_[static_cast<size_t>(order[static_cast<size_t>(p - 1)])] <
                        scene_probs_[static_cast<size_t>(v)]) {
      order[static_cast<size_t>(p)] = order[static_cast<size_t>(p - 1)];
      --p;
    }
    order[static_cast<size_t>(p)] = v;
  }
  for (int m = 0; m < k_ && static_cast<size_t>(m) < scene_probabilities.size(); ++m) {
    scene_probabilities[static_cast<size_t>(m)] =
        scene_probs_[static_cast<size_t>(order[static_cast<size_t>(m)])];
  }
  const auto K = static_cast<size_t>(k_);
  const auto T = static_cast<size_t>(t_f_);
  const std::span<const int> rows = builder_->row_slots();
  for (size_t r = 0; r < rows.size(); ++r) {
    const auto slot = static_cast<size_t>(rows[r]);
    if (slot >= request_index_of_slot_.size()) continue;
    const int i = request_index_of_slot_[slot];
    if (i < 0) continue;                // present, but the cycle did not ask (its agent budget)
    request_index_of_slot_[slot] = -2;  // decoded
    payload::AgentPrediction& a = out[static_cast<size_t>(i)];
    for (size_t m = 0; m < K; ++m) {
      const auto src = static_cast<size_t>(order[m]);
      payload::ModePrediction& mode = a.modes[m];
      mode.probability = agent_probs_[r * K + src];
      const float* p = &traj_map_[(r * K + src) * T * 2];
      for (size_t t = 0; t < T; ++t) mode.points[t] = {p[2 * t], p[2 * t + 1]};
    }
  }
  // Asked for, not present now: constant velocity in every joint scene.
  for (size_t i = 0; i < n_req; ++i) {
    const auto slot = static_cast<size_t>(request.slots[i]);
    if (slot >= request_index_of_slot_.size()) continue;
    const bool decoded = request_index_of_slot_[slot] == -2;
    request_index_of_slot_[slot] = -1;
    if (decoded) continue;
    ++counters_.agents_coasting;
    request.tracks->history(request.slots[i], steps_);
    for (size_t t = 0; t < steps_.size(); ++t) motion_[t] = steps_[t].motion;
    payload::AgentPrediction& a = out[i];
    if (!cv_predict(motion_, dt_s_, future_)) {
      for (size_t t = 0; t < future_.size(); ++t) future_[t] = {std::nanf(""), std::nanf("")};
    }
    for (size_t m = 0; m < K; ++m) {
      a.modes[m].probability = 1.0f / static_cast<float>(K);
      for (size_t t = 0; t < T; ++t) a.modes[m].points[t] = {future_[t].x, future_[t].y};
    }
  }
}

}  // namespace i2x::runtime
