// The generated float model of the committed I2XTraj-RT against the exporter's
// torch outputs on every golden scene (models/i2xtraj-rt/golden): the same
// preprocessed inputs in, the same predictions out, to max abs 1e-4 m.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "i2x/testing/allocation_counter.h"
#include "i2x/testing/golden_tensors.h"
#include "i2xtraj_rt.h"

namespace {

namespace fs = std::filesystem;
using Model = i2x::models::I2xTrajRt;
const fs::path kGolden = fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden";

template <typename T>
std::vector<T> load(const fs::path& dir, const std::string& manifest, const std::string& name,
                    size_t elements, int* rows = nullptr) {
  return i2x::testing::load_golden_tensor<T>(dir, manifest, name, elements, rows);
}

std::vector<fs::path> scenes() {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(kGolden)) {
    if (e.is_directory()) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

double max_abs_diff(const float* a, const float* b, size_t n) {
  double m = 0.0;
  for (size_t i = 0; i < n; ++i) m = std::max(m, std::fabs(double{a[i]} - double{b[i]}));
  return m;
}

TEST(I2xTrajRtGolden, GeneratedModelMatchesTorchOnEveryGoldenScene) {
  const auto dirs = scenes();
  ASSERT_GE(dirs.size(), 8u);
  // The persistent part is a member of MB: the model lives on the heap, made at
  // start-up, as does its scratch workspace.
  auto model = std::make_unique<Model>();
  auto scratch = std::make_unique<Model::Workspace>();
  std::vector<float> traj_map(Model::k_traj_map_elements), traj_local(Model::k_traj_local_elements),
      agent_probs(Model::k_agent_probs_elements), scene_probs(Model::k_scene_probs_elements);
  std::vector<int64_t> mode_order(Model::k_mode_order_elements);
  double worst_traj = 0.0, worst_prob = 0.0;
  for (const fs::path& dir : dirs) {
    SCOPED_TRACE(dir.filename().string());
    const auto lane_attr =
        load<float>(dir, "inputs.json", "lane_attr", Model::k_lane_attr_elements);
    const auto lane_nbr_index =
        load<int64_t>(dir, "inputs.json", "lane_nbr_index", Model::k_lane_nbr_index_elements);
    const auto lane_nbr_edge =
        load<float>(dir, "inputs.json", "lane_nbr_edge", Model::k_lane_nbr_edge_elements);
    const auto lane_nbr_mask =
        load<float>(dir, "inputs.json", "lane_nbr_mask", Model::k_lane_nbr_mask_elements);
    const auto light_dir =
        load<float>(dir, "inputs.json", "light_dir", Model::k_light_dir_elements);
    const auto mode_bounds =
        load<float>(dir, "inputs.json", "mode_bounds", Model::k_mode_bounds_elements);
    model->init({.lane_attr = lane_attr.data(),
                 .lane_nbr_index = lane_nbr_index.data(),
                 .lane_nbr_edge = lane_nbr_edge.data(),
                 .lane_nbr_mask = lane_nbr_mask.data(),
                 .light_dir = light_dir.data(),
                 .mode_bounds = mode_bounds.data()},
                scratch->bytes);

    const auto agent_feat =
        load<float>(dir, "inputs.json", "agent_feat", Model::k_agent_feat_elements);
    const auto agent_mask =
        load<float>(dir, "inputs.json", "agent_mask", Model::k_agent_mask_elements);
    const auto hist_edge =
        load<float>(dir, "inputs.json", "hist_edge", Model::k_hist_edge_elements);
    const auto agent_nbr_index =
        load<int64_t>(dir, "inputs.json", "agent_nbr_index", Model::k_agent_nbr_index_elements);
    const auto agent_nbr_edge =
        load<float>(dir, "inputs.json", "agent_nbr_edge", Model::k_agent_nbr_edge_elements);
    const auto agent_nbr_mask =
        load<float>(dir, "inputs.json", "agent_nbr_mask", Model::k_agent_nbr_mask_elements);
    const auto lane_index =
        load<int64_t>(dir, "inputs.json", "lane_index", Model::k_lane_index_elements);
    const auto lane_edge =
        load<float>(dir, "inputs.json", "lane_edge", Model::k_lane_edge_elements);
    const auto lane_edge_mask =
        load<float>(dir, "inputs.json", "lane_edge_mask", Model::k_lane_edge_mask_elements);
    const auto light_edge =
        load<float>(dir, "inputs.json", "light_edge", Model::k_light_edge_elements);
    const auto light_time =
        load<float>(dir, "inputs.json", "light_time", Model::k_light_time_elements);
    const auto light_mask =
        load<float>(dir, "inputs.json", "light_mask", Model::k_light_mask_elements);
    const auto agent_pose =
        load<float>(dir, "inputs.json", "agent_pose", Model::k_agent_pose_elements);
    const Model::Inputs in{.agent_feat = agent_feat.data(),
                           .agent_mask = agent_mask.data(),
                           .hist_edge = hist_edge.data(),
                           .agent_nbr_index = agent_nbr_index.data(),
                           .agent_nbr_edge = agent_nbr_edge.data(),
                           .agent_nbr_mask = agent_nbr_mask.data(),
                           .lane_index = lane_index.data(),
                           .lane_edge = lane_edge.data(),
                           .lane_edge_mask = lane_edge_mask.data(),
                           .light_edge = light_edge.data(),
                           .light_time = light_time.data(),
                           .light_mask = light_mask.data(),
                           .agent_pose = agent_pose.data()};
    const Model::Outputs out{.traj_map = traj_map.data(),
                             .traj_local = traj_local.data(),
                             .agent_probs = agent_probs.data(),
                             .scene_probs = scene_probs.data(),
                             .mode_order = mode_order.data()};
    uint64_t allocations = 0;
    {
      i2x::testing::CountAllocations scope;
      model->run(in, out, scratch->bytes);
      allocations = scope.count();
    }
    EXPECT_EQ(allocations, 0u);
    EXPECT_EQ(model->index_errors(), 0);

    int rows = 0;
    const auto want_map =
        load<float>(dir, "outputs.json", "traj_map", Model::k_traj_map_elements, &rows);
    const auto want_local =
        load<float>(dir, "outputs.json", "traj_local", Model::k_traj_local_elements);
    const auto want_agent =
        load<float>(dir, "outputs.json", "agent_probs", Model::k_agent_probs_elements);
    const auto want_scene =
        load<float>(dir, "outputs.json", "scene_probs", Model::k_scene_probs_elements);
    const auto want_order =
        load<int64_t>(dir, "outputs.json", "mode_order", Model::k_mode_order_elements);
    const size_t per_agent = Model::k_traj_map_elements / Model::kN_max;
    const size_t n = static_cast<size_t>(rows);
    const double traj = std::max(max_abs_diff(traj_map.data(), want_map.data(), n * per_agent),
                                 max_abs_diff(traj_local.data(), want_local.data(), n * per_agent));
    const double prob = std::max(
        max_abs_diff(agent_probs.data(), want_agent.data(), n * static_cast<size_t>(Model::kK)),
        max_abs_diff(scene_probs.data(), want_scene.data(), Model::k_scene_probs_elements));
    EXPECT_LE(traj, 1e-4) << "metres";
    EXPECT_LE(prob, 1e-5);
    EXPECT_EQ(mode_order, want_order);
    worst_traj = std::max(worst_traj, traj);
    worst_prob = std::max(worst_prob, prob);
  }
  std::printf(
      "generated I2XTraj-RT vs torch on %zu golden scenes: max abs %.2e m on positions, "
      "%.2e on probabilities\n",
      dirs.size(), worst_traj, worst_prob);
}

}  // namespace
