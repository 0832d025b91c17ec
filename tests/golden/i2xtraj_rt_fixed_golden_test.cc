// The generated fixed-point model of the committed I2XTraj-RT (issue 19) on
// every golden scene (models/i2xtraj-rt/golden):
//  - its output bytes hash (FNV-1a 64 over traj_map, traj_local, agent_probs,
//    scene_probs, mode_order of every scene, in order) to the committed value
//    in i2xtraj_rt_fixed_golden.txt: host, qemu-aarch64 and qemu-arm must all
//    give it (label golden);
//  - it stays within the bounds below of the generated float model;
//  - run() makes no heap allocation and counts no saturated input on clean
//    scenes; NaN / inf / out-of-range inputs saturate and are counted.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "i2x/testing/allocation_counter.h"
#include "i2x/testing/golden_scene.h"
#include "i2xtraj_rt.h"
#include "i2xtraj_rt_fixed.h"

namespace {

namespace fs = std::filesystem;
using namespace i2x::golden;
using Fixed = i2x::models::I2xTrajRtFixed;
using Float = i2x::models::I2xTrajRt;
const fs::path kHash = fs::path(I2X_SOURCE_DIR) / "tests/golden/i2xtraj_rt_fixed_golden.txt";

template <class Model>
Result run(Model& model, typename Model::Workspace& scratch, const Scene& s) {
  return i2x::golden::run(model, scratch.bytes, s, [](auto&& f) {
    i2x::testing::CountAllocations scope;
    f();
    return scope.count();
  });
}

void fnv1a(uint64_t* h, const void* data, size_t bytes) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < bytes; ++i) *h = (*h ^ p[i]) * 1099511628211ull;
}

TEST(I2xTrajRtFixedGolden, SameBytesEverywhereWithinBoundsOfFloatNoAllocation) {
  const auto dirs = scenes();
  ASSERT_GE(dirs.size(), 8u);
  auto fixed = std::make_unique<Fixed>();
  auto fixed_scratch = std::make_unique<Fixed::Workspace>();
  auto flt = std::make_unique<Float>();
  auto float_scratch = std::make_unique<Float::Workspace>();
  uint64_t hash = 1469598103934665603ull;
  OutputError error;
  for (const fs::path& dir : dirs) {
    SCOPED_TRACE(dir.filename().string());
    const Scene s = read_scene<Float>(dir);
    const Result q = run(*fixed, *fixed_scratch, s);
    const Result f = run(*flt, *float_scratch, s);
    EXPECT_EQ(q.allocations, 0u);
    EXPECT_EQ(fixed->index_errors(), 0);
    EXPECT_EQ(fixed->saturated_inputs(), 0);
    fnv1a(&hash, q.traj_map.data(), q.traj_map.size() * sizeof(float));
    fnv1a(&hash, q.traj_local.data(), q.traj_local.size() * sizeof(float));
    fnv1a(&hash, q.agent_probs.data(), q.agent_probs.size() * sizeof(float));
    fnv1a(&hash, q.scene_probs.data(), q.scene_probs.size() * sizeof(float));
    fnv1a(&hash, q.mode_order.data(), q.mode_order.size() * sizeof(int64_t));
    error.add(q, f, s.agents);
  }
  std::printf(
      "fixed vs float on %zu golden scenes: mean %.4f m, last step %.4f m, worst %.3f m, "
      "worst mode probability %.4f (mode order differs in %zu scenes, float gap <= %.4f); "
      "output hash %016llx\n",
      dirs.size(), error.mean(), error.last(), error.worst, error.worst_prob, error.reordered,
      error.swap_gap, static_cast<unsigned long long>(hash));
  // Bounds: twice the fake-quantized model's golden numbers of the issue-19
  // model's quant_report.md (2.8 cm mean, 5.4 cm last step) and the
  // calibration's probability budget (0.05); what the committed model measures
  // is the line above and tests/golden/i2xtraj_rt_fixed_layers.md.
  EXPECT_LE(error.mean(), 0.056);
  EXPECT_LE(error.last(), 0.108);
  EXPECT_LE(error.worst_prob, 0.05);
  std::ifstream want_file(kHash);
  std::string want;
  want_file >> want;
  char got[17];
  std::snprintf(got, sizeof(got), "%016llx", static_cast<unsigned long long>(hash));
  EXPECT_EQ(want, std::string(got)) << "the fixed-point output bytes changed (" << kHash << ")";
}

// Bad input: NaN, inf and values far beyond the calibrated ranges saturate at
// the boundary, are counted, and nothing traps (UBSan in host-debug-asan).
TEST(I2xTrajRtFixedGolden, BadInputsSaturateAndAreCounted) {
  Scene s = read_scene<Fixed>(scenes().at(0));
  s.agent_feat[0] = std::numeric_limits<float>::quiet_NaN();
  s.agent_feat[1] = std::numeric_limits<float>::infinity();
  s.hist_edge[0] = -1e30f;
  s.agent_pose[0] = 1e9f;
  s.agent_mask[0] = 0.5f;
  s.light_time[0] = -std::numeric_limits<float>::infinity();
  auto fixed = std::make_unique<Fixed>();
  auto scratch = std::make_unique<Fixed::Workspace>();
  const Result q = run(*fixed, *scratch, s);
  EXPECT_EQ(q.allocations, 0u);
  EXPECT_EQ(fixed->saturated_inputs(), 6);
  for (float v : q.traj_map) ASSERT_TRUE(std::isfinite(v));
  for (float v : q.scene_probs) ASSERT_TRUE(std::isfinite(v));
}

// What init() computes for run() (the map encoder) lives in the model's
// persistent part: a scratch workspace overwritten between init() and run()
// (another model, or another size, ran in it) gives the same bits.
TEST(I2xTrajRtFixedGolden, RunNeedsNothingFromInitInTheScratch) {
  const Scene s = read_scene<Fixed>(scenes().at(0));
  auto fixed = std::make_unique<Fixed>();
  auto scratch = std::make_unique<Fixed::Workspace>();
  const Result alone = i2x::golden::run(*fixed, scratch->bytes, s, run_plainly);
  std::fill(std::begin(scratch->bytes), std::end(scratch->bytes), 0xa5);
  const Result again = run_only(*fixed, scratch->bytes, s, run_plainly);
  EXPECT_EQ(again.traj_map, alone.traj_map);
  EXPECT_EQ(again.traj_local, alone.traj_local);
  EXPECT_EQ(again.agent_probs, alone.agent_probs);
  EXPECT_EQ(again.scene_probs, alone.scene_probs);
  EXPECT_EQ(again.mode_order, alone.mode_order);
}

}  // namespace
