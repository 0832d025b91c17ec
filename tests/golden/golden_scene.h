// The exporter's golden scenes (models/i2xtraj-rt/golden/scene_*) as model
// inputs, and one init() + run() of any generated I2XTraj-RT class (float or
// fixed point: the same Inputs / Outputs), for the golden tests and the
// layer-by-layer report.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "i2x/testing/golden_tensors.h"
#include "i2xtraj_rt.h"

namespace i2x::golden {

namespace fs = std::filesystem;
using Float = i2x::models::I2xTrajRt;
inline const fs::path kGolden = fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden";

template <typename T>
std::vector<T> load(const fs::path& dir, const std::string& name, size_t elements,
                    int* rows = nullptr) {
  return i2x::testing::load_golden_tensor<T>(dir, "inputs.json", name, elements, rows);
}

inline std::vector<fs::path> scenes() {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(kGolden)) {
    if (e.is_directory()) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

struct Scene {
  std::vector<float> lane_attr, lane_nbr_edge, lane_nbr_mask, light_dir, mode_bounds, agent_feat,
      agent_mask, hist_edge, agent_nbr_edge, agent_nbr_mask, lane_edge, lane_edge_mask, light_edge,
      light_time, light_mask, agent_pose;
  std::vector<int64_t> lane_nbr_index, agent_nbr_index, lane_index;
  int agents = 0;
};

inline Scene read_scene(const fs::path& d) {
  Scene s;
  s.lane_attr = load<float>(d, "lane_attr", Float::k_lane_attr_elements);
  s.lane_nbr_index = load<int64_t>(d, "lane_nbr_index", Float::k_lane_nbr_index_elements);
  s.lane_nbr_edge = load<float>(d, "lane_nbr_edge", Float::k_lane_nbr_edge_elements);
  s.lane_nbr_mask = load<float>(d, "lane_nbr_mask", Float::k_lane_nbr_mask_elements);
  s.light_dir = load<float>(d, "light_dir", Float::k_light_dir_elements);
  s.mode_bounds = load<float>(d, "mode_bounds", Float::k_mode_bounds_elements);
  s.agent_feat = load<float>(d, "agent_feat", Float::k_agent_feat_elements);
  s.agent_mask = load<float>(d, "agent_mask", Float::k_agent_mask_elements);
  s.hist_edge = load<float>(d, "hist_edge", Float::k_hist_edge_elements);
  s.agent_nbr_index = load<int64_t>(d, "agent_nbr_index", Float::k_agent_nbr_index_elements);
  s.agent_nbr_edge = load<float>(d, "agent_nbr_edge", Float::k_agent_nbr_edge_elements);
  s.agent_nbr_mask = load<float>(d, "agent_nbr_mask", Float::k_agent_nbr_mask_elements);
  s.lane_index = load<int64_t>(d, "lane_index", Float::k_lane_index_elements);
  s.lane_edge = load<float>(d, "lane_edge", Float::k_lane_edge_elements);
  s.lane_edge_mask = load<float>(d, "lane_edge_mask", Float::k_lane_edge_mask_elements);
  s.light_edge = load<float>(d, "light_edge", Float::k_light_edge_elements);
  s.light_time = load<float>(d, "light_time", Float::k_light_time_elements);
  s.light_mask = load<float>(d, "light_mask", Float::k_light_mask_elements);
  s.agent_pose = load<float>(d, "agent_pose", Float::k_agent_pose_elements, &s.agents);
  return s;
}

struct Result {
  std::vector<float> traj_map = std::vector<float>(Float::k_traj_map_elements);
  std::vector<float> traj_local = std::vector<float>(Float::k_traj_local_elements);
  std::vector<float> agent_probs = std::vector<float>(Float::k_agent_probs_elements);
  std::vector<float> scene_probs = std::vector<float>(Float::k_scene_probs_elements);
  std::vector<int64_t> mode_order = std::vector<int64_t>(Float::k_mode_order_elements);
  uint64_t allocations = 0;
};

// init() then run() on one scene; `Around` wraps run() (an allocation counter).
template <class Model, class Around>
Result run(Model& model, unsigned char* scratch, const Scene& s, Around around) {
  model.init({.lane_attr = s.lane_attr.data(),
              .lane_nbr_index = s.lane_nbr_index.data(),
              .lane_nbr_edge = s.lane_nbr_edge.data(),
              .lane_nbr_mask = s.lane_nbr_mask.data(),
              .light_dir = s.light_dir.data(),
              .mode_bounds = s.mode_bounds.data()},
             scratch);
  Result r;
  const typename Model::Inputs in{.agent_feat = s.agent_feat.data(),
                                  .agent_mask = s.agent_mask.data(),
                                  .hist_edge = s.hist_edge.data(),
                                  .agent_nbr_index = s.agent_nbr_index.data(),
                                  .agent_nbr_edge = s.agent_nbr_edge.data(),
                                  .agent_nbr_mask = s.agent_nbr_mask.data(),
                                  .lane_index = s.lane_index.data(),
                                  .lane_edge = s.lane_edge.data(),
                                  .lane_edge_mask = s.lane_edge_mask.data(),
                                  .light_edge = s.light_edge.data(),
                                  .light_time = s.light_time.data(),
                                  .light_mask = s.light_mask.data(),
                                  .agent_pose = s.agent_pose.data()};
  const typename Model::Outputs out{.traj_map = r.traj_map.data(),
                                    .traj_local = r.traj_local.data(),
                                    .agent_probs = r.agent_probs.data(),
                                    .scene_probs = r.scene_probs.data(),
                                    .mode_order = r.mode_order.data()};
  r.allocations = around([&] { model.run(in, out, scratch); });
  return r;
}

// The column of maneuver interval `interval` in the sorted mode order
// (mode_order[k] is the interval of column k).
inline size_t column(const Result& r, int64_t interval) {
  for (size_t k = 0; k < r.mode_order.size(); ++k) {
    if (r.mode_order[k] == interval) return k;
  }
  return r.mode_order.size();
}

// traj_map of one agent in maneuver-interval order (the Gather by mode_order
// undone), so a swap of two nearly equal scene probabilities is not metres.
inline float at(const Result& r, size_t agent, int64_t interval, size_t step, int xy) {
  constexpr size_t kSteps = static_cast<size_t>(Float::kT_f);
  constexpr size_t kModes = static_cast<size_t>(Float::kK);
  const size_t k = column(r, interval);
  if (k >= kModes) return std::numeric_limits<float>::quiet_NaN();
  return r.traj_map[((agent * kModes + k) * kSteps + step) * 2 + static_cast<size_t>(xy)];
}

// An agent's probability of one interval (agent_probs is in the sorted order too).
inline float prob(const Result& r, size_t agent, int64_t interval) {
  constexpr size_t kModes = static_cast<size_t>(Float::kK);
  const size_t k = column(r, interval);
  return k >= kModes ? std::numeric_limits<float>::quiet_NaN() : r.agent_probs[agent * kModes + k];
}

// Fixed vs float outputs over the present agents, as quant/ measures its
// fake quantization (quant/README.md, "Output error"): position error in
// metres over every mode and step in interval order, at the last step, the
// worst difference of a mode probability (agent_probs, scene_probs), and the
// scenes whose mode order differs, with the largest float gap between two
// scene probabilities the fixed model ordered the other way.
struct OutputError {
  double sum = 0.0, last_sum = 0.0, worst = 0.0, worst_prob = 0.0, swap_gap = 0.0;
  size_t count = 0, last_count = 0, reordered = 0;
  void add(const Result& q, const Result& f, int agents) {
    constexpr size_t kSteps = static_cast<size_t>(Float::kT_f);
    for (size_t a = 0; a < static_cast<size_t>(agents); ++a) {
      for (int64_t k = 0; k < Float::kK; ++k) {
        for (size_t t = 0; t < kSteps; ++t) {
          const double e = std::hypot(at(q, a, k, t, 0) - at(f, a, k, t, 0),
                                      at(q, a, k, t, 1) - at(f, a, k, t, 1));
          sum += e;
          ++count;
          worst = std::max(worst, e);
          if (t + 1 == kSteps) {
            last_sum += e;
            ++last_count;
          }
        }
        worst_prob = std::max(worst_prob, std::fabs(double{prob(q, a, k)} - prob(f, a, k)));
      }
    }
    // scene_probs is sorted too (descending, TopK's values): per interval.
    auto scene = [](const Result& r, int64_t interval) {
      const size_t k = column(r, interval);
      return k < r.scene_probs.size() ? double{r.scene_probs[k]} : std::nan("");
    };
    for (int64_t k = 0; k < Float::kK; ++k)
      worst_prob = std::max(worst_prob, std::fabs(scene(q, k) - scene(f, k)));
    if (q.mode_order != f.mode_order) ++reordered;
    // A pair the fixed model ordered the other way: its float gap.
    for (size_t i = 0; i < q.mode_order.size(); ++i) {
      for (size_t j = i + 1; j < q.mode_order.size(); ++j) {
        const double a = scene(f, q.mode_order[i]);
        const double b = scene(f, q.mode_order[j]);
        if (a < b) swap_gap = std::max(swap_gap, b - a);
      }
    }
  }
  double mean() const { return sum / static_cast<double>(count); }
  double last() const { return last_sum / static_cast<double>(last_count); }
};

}  // namespace i2x::golden
