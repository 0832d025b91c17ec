// The generated float model of the committed I2XTraj-RT against the exporter's
// torch outputs on every golden scene (models/i2xtraj-rt/golden): the same
// preprocessed inputs in, the same predictions out, to max abs 1e-4 m.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <vector>

#include "i2x/testing/allocation_counter.h"
#include "i2x/testing/golden_scene.h"
#include "i2xtraj_rt.h"

namespace {

namespace fs = std::filesystem;
using namespace i2x::golden;
using Model = i2x::models::I2xTrajRt;

template <class T>
double max_abs_diff(const std::vector<T>& a, const std::vector<T>& b, size_t n) {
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
  double worst_traj = 0.0, worst_prob = 0.0;
  for (const fs::path& dir : dirs) {
    SCOPED_TRACE(dir.filename().string());
    const Result got = run(*model, scratch->bytes, read_scene<Model>(dir), [](auto&& f) {
      i2x::testing::CountAllocations scope;
      f();
      return scope.count();
    });
    EXPECT_EQ(got.allocations, 0u);
    EXPECT_EQ(model->index_errors(), 0);

    int rows = 0;
    const Result want = read_expected<Model>(dir, &rows);
    const size_t per_agent = Model::k_traj_map_elements / Model::kN_max;
    const size_t n = static_cast<size_t>(rows);
    const double traj = std::max(max_abs_diff(got.traj_map, want.traj_map, n * per_agent),
                                 max_abs_diff(got.traj_local, want.traj_local, n * per_agent));
    const double prob =
        std::max(max_abs_diff(got.agent_probs, want.agent_probs, n * got.modes),
                 max_abs_diff(got.scene_probs, want.scene_probs, got.scene_probs.size()));
    EXPECT_LE(traj, 1e-4) << "metres";
    EXPECT_LE(prob, 1e-5);
    EXPECT_EQ(got.mode_order, want.mode_order);
    worst_traj = std::max(worst_traj, traj);
    worst_prob = std::max(worst_prob, prob);
  }
  std::printf(
      "generated I2XTraj-RT vs torch on %zu golden scenes: max abs %.2e m on positions, "
      "%.2e on probabilities\n",
      dirs.size(), worst_traj, worst_prob);
}

}  // namespace
