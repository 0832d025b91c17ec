// The committed model generated for 16 agents (i2x-codegen --dim N_max=16)
// against the same model at the card's 256, on every golden scene that fits
// in 16: the same outputs for the present agents, from one shared weights blob.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "i2x/testing/golden_tensors.h"
#include "i2xtraj_rt_resized_n16.h"
#include "i2xtraj_rt_resized_n256.h"

namespace {

namespace fs = std::filesystem;
using Small = i2x::test_models::I2xTrajRtN16;
using Full = i2x::test_models::I2xTrajRtN256;

template <class Model>
struct Outputs {
  std::vector<float> traj_map = std::vector<float>(Model::k_traj_map_elements);
  std::vector<float> traj_local = std::vector<float>(Model::k_traj_local_elements);
  std::vector<float> agent_probs = std::vector<float>(Model::k_agent_probs_elements);
  std::vector<float> scene_probs = std::vector<float>(Model::k_scene_probs_elements);
  std::vector<int64_t> mode_order = std::vector<int64_t>(Model::k_mode_order_elements);
};

// Runs `Model` on the scene in `dir`; returns its index errors.
template <class Model>
int64_t run(const fs::path& dir, Outputs<Model>* o) {
  using i2x::testing::load_golden_tensor;
  const std::string m = "inputs.json";
#define I2X_LOAD(T, name) \
  const auto name = load_golden_tensor<T>(dir, m, #name, Model::k_##name##_elements)
  I2X_LOAD(float, lane_attr);
  I2X_LOAD(int64_t, lane_nbr_index);
  I2X_LOAD(float, lane_nbr_edge);
  I2X_LOAD(float, lane_nbr_mask);
  I2X_LOAD(float, light_dir);
  I2X_LOAD(float, mode_bounds);
  I2X_LOAD(float, agent_feat);
  I2X_LOAD(float, agent_mask);
  I2X_LOAD(float, hist_edge);
  I2X_LOAD(int64_t, agent_nbr_index);
  I2X_LOAD(float, agent_nbr_edge);
  I2X_LOAD(float, agent_nbr_mask);
  I2X_LOAD(int64_t, lane_index);
  I2X_LOAD(float, lane_edge);
  I2X_LOAD(float, lane_edge_mask);
  I2X_LOAD(float, light_edge);
  I2X_LOAD(float, light_time);
  I2X_LOAD(float, light_mask);
  I2X_LOAD(float, agent_pose);
#undef I2X_LOAD
  auto model = std::make_unique<Model>();
  model->init({lane_attr.data(), lane_nbr_index.data(), lane_nbr_edge.data(), lane_nbr_mask.data(),
               light_dir.data(), mode_bounds.data()});
  model->run({agent_feat.data(), agent_mask.data(), hist_edge.data(), agent_nbr_index.data(),
              agent_nbr_edge.data(), agent_nbr_mask.data(), lane_index.data(), lane_edge.data(),
              lane_edge_mask.data(), light_edge.data(), light_time.data(), light_mask.data(),
              agent_pose.data()},
             {o->traj_map.data(), o->traj_local.data(), o->agent_probs.data(),
              o->scene_probs.data(), o->mode_order.data()});
  return model->index_errors();
}

float max_diff(const std::vector<float>& a, const std::vector<float>& b, size_t count) {
  float d = 0;
  for (size_t i = 0; i < count; ++i) d = std::max(d, std::abs(a[i] - b[i]));
  return d;
}

TEST(ResizedModel, SixteenAgentsGiveTheSameOutputsAsTheFullSize) {
  static_assert(Small::kN_max == 16 && Full::kN_max == 256);
  // The weights blob is one (codegen_generate_test compares its hash); only
  // the constants that follow N (uniform fills) differ in size.
  EXPECT_LT(Full::kWeightBytes - Small::kWeightBytes, 64u * 1024u);
  EXPECT_LT(Small::kArenaBytes, Full::kArenaBytes);
  int scenes = 0;
  for (const auto& e :
       fs::directory_iterator(fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden")) {
    if (!e.is_directory()) continue;
    int rows = 0;
    i2x::testing::load_golden_tensor<float>(e.path(), "inputs.json", "agent_mask",
                                            Full::k_agent_mask_elements, &rows);
    if (rows > Small::kN_max) continue;
    Outputs<Small> small;
    Outputs<Full> full;
    EXPECT_EQ(run<Small>(e.path(), &small), 0);
    EXPECT_EQ(run<Full>(e.path(), &full), 0);
    const size_t per_agent = Small::k_traj_map_elements / Small::kN_max;
    const size_t present = static_cast<size_t>(rows);
    EXPECT_LE(max_diff(small.traj_map, full.traj_map, present * per_agent), 1e-5f) << e.path();
    EXPECT_LE(max_diff(small.traj_local, full.traj_local, present * per_agent), 1e-5f) << e.path();
    EXPECT_LE(max_diff(small.agent_probs, full.agent_probs, present * 6), 1e-5f) << e.path();
    EXPECT_LE(max_diff(small.scene_probs, full.scene_probs, 6), 1e-5f) << e.path();
    EXPECT_EQ(small.mode_order, full.mode_order) << e.path();
    ++scenes;
  }
  EXPECT_GE(scenes, 4);
}

}  // namespace
