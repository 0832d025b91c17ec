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

#include "i2x/testing/golden_scene.h"
#include "i2xtraj_rt_resized_n16.h"
#include "i2xtraj_rt_resized_n256.h"

namespace {

namespace fs = std::filesystem;
using Small = i2x::test_models::I2xTrajRtN16;
using Full = i2x::test_models::I2xTrajRtN256;

using namespace i2x::golden;

// Runs `Model` on the scene in `dir` with a workspace of its own.
template <class Model>
Result run_alone(const fs::path& dir) {
  auto model = std::make_unique<Model>();
  auto scratch = std::make_unique<typename Model::Workspace>();
  Result r = run(*model, scratch->bytes, read_scene<Model>(dir), run_plainly);
  EXPECT_EQ(model->index_errors(), 0);
  return r;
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
  int compared = 0;
  for (const fs::path& dir : scenes()) {
    SCOPED_TRACE(dir.filename().string());
    int rows = 0;
    load<float>(dir, "agent_mask", Full::k_agent_mask_elements, &rows);
    if (rows > Small::kN_max) continue;
    const Result small = run_alone<Small>(dir);
    const Result full = run_alone<Full>(dir);
    const size_t per_agent = Small::k_traj_map_elements / Small::kN_max;
    const size_t present = static_cast<size_t>(rows);
    EXPECT_LE(max_diff(small.traj_map, full.traj_map, present * per_agent), 1e-5f);
    EXPECT_LE(max_diff(small.traj_local, full.traj_local, present * per_agent), 1e-5f);
    EXPECT_LE(max_diff(small.agent_probs, full.agent_probs, present * 6), 1e-5f);
    EXPECT_LE(max_diff(small.scene_probs, full.scene_probs, 6), 1e-5f);
    EXPECT_EQ(small.mode_order, full.mode_order);
    ++compared;
  }
  EXPECT_GE(compared, 4);
}

TEST(ResizedModel, OneScratchWorkspaceServesBothSizes) {
  // What init() computes lives in each model's persistent part; the scratch
  // keeps nothing between calls, so one workspace of the larger size serves
  // both, whatever ran in it before: the same bits as a workspace each.
  static_assert(Small::kScratchBytes < Full::kScratchBytes);
  static_assert(Small::kPersistentBytes < 1024 * 1024 && Full::kPersistentBytes < 1024 * 1024);
  const fs::path dir = kGolden / "scene_01";
  const Result small_alone = run_alone<Small>(dir);
  const Result full_alone = run_alone<Full>(dir);

  const Scene small_scene = read_scene<Small>(dir);
  const Scene full_scene = read_scene<Full>(dir);
  auto small = std::make_unique<Small>();
  auto full = std::make_unique<Full>();
  auto shared = std::make_unique<Full::Workspace>();
  std::fill(std::begin(shared->bytes), std::end(shared->bytes), 0xa5);  // not zeros
  small->init(map_inputs<Small>(small_scene), shared->bytes);
  full->init(map_inputs<Full>(full_scene), shared->bytes);  // overwrites what small's init() left
  for (int round = 0; round < 2; ++round) {
    const Result s = run_only(*small, shared->bytes, small_scene, run_plainly);
    const Result f = run_only(*full, shared->bytes, full_scene, run_plainly);
    EXPECT_EQ(s.traj_map, small_alone.traj_map) << round;
    EXPECT_EQ(s.agent_probs, small_alone.agent_probs) << round;
    EXPECT_EQ(s.mode_order, small_alone.mode_order) << round;
    EXPECT_EQ(f.traj_map, full_alone.traj_map) << round;
    EXPECT_EQ(f.agent_probs, full_alone.agent_probs) << round;
    EXPECT_EQ(f.scene_probs, full_alone.scene_probs) << round;
  }
}

}  // namespace
