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

// A golden scene's inputs, read for `Model`'s sizes.
template <class Model>
struct Scene {
  template <class T>
  static std::vector<T> load(const fs::path& dir, const char* name, size_t elements) {
    return i2x::testing::load_golden_tensor<T>(dir, "inputs.json", name, elements);
  }
#define I2X_LOAD(T, name) std::vector<T> name = load<T>(dir, #name, Model::k_##name##_elements)
  explicit Scene(const fs::path& d) : dir(d) {}
  fs::path dir;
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

  typename Model::StaticInputs map() const {
    return {.lane_attr = lane_attr.data(),
            .lane_nbr_index = lane_nbr_index.data(),
            .lane_nbr_edge = lane_nbr_edge.data(),
            .lane_nbr_mask = lane_nbr_mask.data(),
            .light_dir = light_dir.data(),
            .mode_bounds = mode_bounds.data()};
  }
  typename Model::Inputs cycle() const {
    return {.agent_feat = agent_feat.data(),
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
  }
};

template <class Model>
typename Model::Outputs bind(Outputs<Model>* o) {
  return {.traj_map = o->traj_map.data(),
          .traj_local = o->traj_local.data(),
          .agent_probs = o->agent_probs.data(),
          .scene_probs = o->scene_probs.data(),
          .mode_order = o->mode_order.data()};
}

// Runs `Model` on the scene in `dir` with a workspace of its own; returns its index errors.
template <class Model>
int64_t run(const fs::path& dir, Outputs<Model>* o) {
  const Scene<Model> scene(dir);
  auto model = std::make_unique<Model>();
  auto scratch = std::make_unique<typename Model::Workspace>();
  model->init(scene.map(), scratch->bytes);
  model->run(scene.cycle(), bind(o), scratch->bytes);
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

TEST(ResizedModel, OneScratchWorkspaceServesBothSizes) {
  // What init() computes lives in each model's persistent part; the scratch
  // keeps nothing between calls, so one workspace of the larger size serves
  // both, whatever ran in it before: the same bits as a workspace each.
  static_assert(Small::kScratchBytes < Full::kScratchBytes);
  static_assert(Small::kPersistentBytes < 1024 * 1024 && Full::kPersistentBytes < 1024 * 1024);
  const fs::path dir = fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden/scene_01";
  Outputs<Small> small_alone;
  Outputs<Full> full_alone;
  run<Small>(dir, &small_alone);
  run<Full>(dir, &full_alone);

  const Scene<Small> small_scene(dir);
  const Scene<Full> full_scene(dir);
  auto small = std::make_unique<Small>();
  auto full = std::make_unique<Full>();
  auto shared = std::make_unique<Full::Workspace>();
  std::fill(std::begin(shared->bytes), std::end(shared->bytes), 0xa5);  // not zeros
  small->init(small_scene.map(), shared->bytes);
  full->init(full_scene.map(), shared->bytes);  // overwrites what small's init() left there
  for (int round = 0; round < 2; ++round) {
    Outputs<Small> s;
    Outputs<Full> f;
    small->run(small_scene.cycle(), bind(&s), shared->bytes);
    full->run(full_scene.cycle(), bind(&f), shared->bytes);
    EXPECT_EQ(s.traj_map, small_alone.traj_map) << round;
    EXPECT_EQ(s.agent_probs, small_alone.agent_probs) << round;
    EXPECT_EQ(s.mode_order, small_alone.mode_order) << round;
    EXPECT_EQ(f.traj_map, full_alone.traj_map) << round;
    EXPECT_EQ(f.agent_probs, full_alone.agent_probs) << round;
    EXPECT_EQ(f.scene_probs, full_alone.scene_probs) << round;
  }
}

}  // namespace
