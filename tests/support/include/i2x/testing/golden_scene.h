// The exporter's golden scenes (models/i2xtraj-rt/golden/scene_*) as model
// inputs, and one init() + run() of any generated I2XTraj-RT class (float or
// fixed point, any N_max: the same Inputs / Outputs), for the golden tests,
// the re-sized model's test and the layer-by-layer report.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "i2x/runtime/model_binding.h"
#include "i2x/testing/golden_tensors.h"

namespace i2x::golden {

namespace fs = std::filesystem;
inline const fs::path kGolden = fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden";

template <typename T>
std::vector<T> load(const fs::path& dir, const std::string& name, size_t elements,
                    int* rows = nullptr, const char* manifest = "inputs.json") {
  return i2x::testing::load_golden_tensor<T>(dir, manifest, name, elements, rows);
}

inline std::vector<fs::path> scenes() {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(kGolden)) {
    if (e.is_directory()) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// A scene's graph inputs at one model's sizes (the agent tensors zero-padded
// to its N_max; `agents` is how many the scene has).
struct Scene {
  std::vector<float> lane_attr, lane_nbr_edge, lane_nbr_mask, light_dir, mode_bounds, agent_feat,
      agent_mask, hist_edge, agent_nbr_edge, agent_nbr_mask, lane_edge, lane_edge_mask, light_edge,
      light_time, light_mask, agent_pose;
  std::vector<int64_t> lane_nbr_index, agent_nbr_index, lane_index;
  int agents = 0;
};

template <class Model>
Scene read_scene(const fs::path& d) {
  Scene s;
  s.lane_attr = load<float>(d, "lane_attr", Model::k_lane_attr_elements);
  s.lane_nbr_index = load<int64_t>(d, "lane_nbr_index", Model::k_lane_nbr_index_elements);
  s.lane_nbr_edge = load<float>(d, "lane_nbr_edge", Model::k_lane_nbr_edge_elements);
  s.lane_nbr_mask = load<float>(d, "lane_nbr_mask", Model::k_lane_nbr_mask_elements);
  s.light_dir = load<float>(d, "light_dir", Model::k_light_dir_elements);
  s.mode_bounds = load<float>(d, "mode_bounds", Model::k_mode_bounds_elements);
  s.agent_feat = load<float>(d, "agent_feat", Model::k_agent_feat_elements);
  s.agent_mask = load<float>(d, "agent_mask", Model::k_agent_mask_elements);
  s.hist_edge = load<float>(d, "hist_edge", Model::k_hist_edge_elements);
  s.agent_nbr_index = load<int64_t>(d, "agent_nbr_index", Model::k_agent_nbr_index_elements);
  s.agent_nbr_edge = load<float>(d, "agent_nbr_edge", Model::k_agent_nbr_edge_elements);
  s.agent_nbr_mask = load<float>(d, "agent_nbr_mask", Model::k_agent_nbr_mask_elements);
  s.lane_index = load<int64_t>(d, "lane_index", Model::k_lane_index_elements);
  s.lane_edge = load<float>(d, "lane_edge", Model::k_lane_edge_elements);
  s.lane_edge_mask = load<float>(d, "lane_edge_mask", Model::k_lane_edge_mask_elements);
  s.light_edge = load<float>(d, "light_edge", Model::k_light_edge_elements);
  s.light_time = load<float>(d, "light_time", Model::k_light_time_elements);
  s.light_mask = load<float>(d, "light_mask", Model::k_light_mask_elements);
  s.agent_pose = load<float>(d, "agent_pose", Model::k_agent_pose_elements, &s.agents);
  return s;
}

// A model's outputs (or the exporter's, read_expected), with the sizes that
// index them.
struct Result {
  std::vector<float> traj_map, traj_local, agent_probs, scene_probs;
  std::vector<int64_t> mode_order;
  size_t modes = 0, steps = 0;  // K and T_f
  uint64_t allocations = 0;
};

template <class Model>
Result sized_result() {
  Result r;
  r.traj_map.resize(Model::k_traj_map_elements);
  r.traj_local.resize(Model::k_traj_local_elements);
  r.agent_probs.resize(Model::k_agent_probs_elements);
  r.scene_probs.resize(Model::k_scene_probs_elements);
  r.mode_order.resize(Model::k_mode_order_elements);
  r.modes = static_cast<size_t>(Model::kK);
  r.steps = static_cast<size_t>(Model::kT_f);
  return r;
}

// The exporter's torch outputs of the scene in `d` (outputs.json) at Model's
// sizes; `rows` gets the number of agents they hold.
template <class Model>
Result read_expected(const fs::path& d, int* rows) {
  Result r = sized_result<Model>();
  r.traj_map = load<float>(d, "traj_map", r.traj_map.size(), rows, "outputs.json");
  r.traj_local = load<float>(d, "traj_local", r.traj_local.size(), nullptr, "outputs.json");
  r.agent_probs = load<float>(d, "agent_probs", r.agent_probs.size(), nullptr, "outputs.json");
  r.scene_probs = load<float>(d, "scene_probs", r.scene_probs.size(), nullptr, "outputs.json");
  r.mode_order = load<int64_t>(d, "mode_order", r.mode_order.size(), nullptr, "outputs.json");
  return r;
}

// A scene as the source i2x::runtime::bind_map_inputs / bind_cycle_inputs
// bind a generated class's input structs from (its vectors' data).
struct SceneTensors {
  const Scene& s;
  const float* lane_attr() const { return s.lane_attr.data(); }
  const int64_t* lane_nbr_index() const { return s.lane_nbr_index.data(); }
  const float* lane_nbr_edge() const { return s.lane_nbr_edge.data(); }
  const float* lane_nbr_mask() const { return s.lane_nbr_mask.data(); }
  const float* light_dir() const { return s.light_dir.data(); }
  const float* mode_bounds() const { return s.mode_bounds.data(); }
  const float* agent_feat() const { return s.agent_feat.data(); }
  const float* agent_mask() const { return s.agent_mask.data(); }
  const float* hist_edge() const { return s.hist_edge.data(); }
  const int64_t* agent_nbr_index() const { return s.agent_nbr_index.data(); }
  const float* agent_nbr_edge() const { return s.agent_nbr_edge.data(); }
  const float* agent_nbr_mask() const { return s.agent_nbr_mask.data(); }
  const int64_t* lane_index() const { return s.lane_index.data(); }
  const float* lane_edge() const { return s.lane_edge.data(); }
  const float* lane_edge_mask() const { return s.lane_edge_mask.data(); }
  const float* light_edge() const { return s.light_edge.data(); }
  const float* light_time() const { return s.light_time.data(); }
  const float* light_mask() const { return s.light_mask.data(); }
  const float* agent_pose() const { return s.agent_pose.data(); }
};

// The generated class's argument structs over a scene and a result.
template <class Model>
typename Model::StaticInputs map_inputs(const Scene& s) {
  return runtime::bind_map_inputs<Model>(SceneTensors{s});
}

template <class Model>
typename Model::Inputs cycle_inputs(const Scene& s) {
  return runtime::bind_cycle_inputs<Model>(SceneTensors{s});
}

template <class Model>
typename Model::Outputs outputs(Result& r) {
  return {.traj_map = r.traj_map.data(),
          .traj_local = r.traj_local.data(),
          .agent_probs = r.agent_probs.data(),
          .scene_probs = r.scene_probs.data(),
          .mode_order = r.mode_order.data()};
}

// The run of an already initialised model on one scene; `Around` wraps
// run() (an allocation counter) and returns what goes in `allocations`.
template <class Model, class Around>
Result run_only(Model& model, unsigned char* scratch, const Scene& s, Around around) {
  Result r = sized_result<Model>();
  const typename Model::Inputs in = cycle_inputs<Model>(s);
  const typename Model::Outputs out = outputs<Model>(r);
  r.allocations = around([&] { model.run(in, out, scratch); });
  return r;
}

// init() then run() on one scene.
template <class Model, class Around>
Result run(Model& model, unsigned char* scratch, const Scene& s, Around around) {
  model.init(map_inputs<Model>(s), scratch);
  return run_only(model, scratch, s, around);
}

// An `Around` that only calls run().
inline constexpr auto run_plainly = [](auto&& f) -> uint64_t {
  f();
  return 0;
};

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
  const size_t k = column(r, interval);
  if (k >= r.modes) return std::numeric_limits<float>::quiet_NaN();
  return r.traj_map[((agent * r.modes + k) * r.steps + step) * 2 + static_cast<size_t>(xy)];
}

// An agent's probability of one interval (agent_probs is in the sorted order too).
inline float prob(const Result& r, size_t agent, int64_t interval) {
  const size_t k = column(r, interval);
  return k >= r.modes ? std::numeric_limits<float>::quiet_NaN()
                      : r.agent_probs[agent * r.modes + k];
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
    const size_t steps = f.steps;
    for (size_t a = 0; a < static_cast<size_t>(agents); ++a) {
      for (int64_t k = 0; k < static_cast<int64_t>(f.modes); ++k) {
        for (size_t t = 0; t < steps; ++t) {
          const double e = std::hypot(at(q, a, k, t, 0) - at(f, a, k, t, 0),
                                      at(q, a, k, t, 1) - at(f, a, k, t, 1));
          sum += e;
          ++count;
          worst = std::max(worst, e);
          if (t + 1 == steps) {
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
    for (int64_t k = 0; k < static_cast<int64_t>(f.modes); ++k)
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
