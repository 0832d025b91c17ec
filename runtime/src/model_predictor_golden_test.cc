// The generated model behind the Predictor interface on every golden scene:
// raw scene -> TrackTable -> scene builder -> generated I2XTraj-RT -> decoded
// joint scenes, against the exporter's torch outputs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "golden_scene.h"
#include "i2x/runtime/model_predictor.h"
#include "i2x/testing/allocation_counter.h"
#include "i2xtraj_rt_sizes.h"

namespace i2x::runtime {
namespace {

using Model = i2x::models::I2xTrajRt;  // the card's size: the golden files' layout
// Every generated size: each scene runs on the smallest that holds its agents.
using Predictor = i2x::models::WithI2xTrajRtSizes<GeneratedModelPredictor>;

TEST(GeneratedModelPredictorGolden, DecodedScenesMatchTorchOnEveryGoldenScene) {
  const ModelCard c = card();
  auto builder = std::make_unique<SceneBuilder>(c);
  double worst_traj = 0.0, worst_prob = 0.0;
  for (const fs::path& dir : golden_scenes()) {
    SCOPED_TRACE(dir.filename().string());
    GoldenScene g = replay_scene(dir, c);
    std::string error;
    ASSERT_TRUE(builder->build_map(g.map, g.heads, &error)) << error;
    Predictor predictor(builder.get(), nullptr, g.table->capacity(), 0.1f);
    ASSERT_TRUE(predictor.init(&error)) << error;
    predictor.set_fixed_lights(g.lights);
    std::vector<int> slots(g.table->live_slots().begin(), g.table->live_slots().end());
    std::vector<payload::AgentPrediction> out(slots.size());
    std::array<float, payload::kMaxModes> scene{};
    const PredictionRequest request{g.table.get(), slots, nullptr};
    bool ok = false;
    uint64_t allocations = 0;
    {
      i2x::testing::CountAllocations scope;
      ok = predictor.predict(request, out, scene);
      allocations = scope.count();
    }
    ASSERT_TRUE(ok);
    EXPECT_EQ(allocations, 0u);
    EXPECT_EQ(predictor.counters().index_errors, 0u);
    EXPECT_EQ(predictor.last_variant(),
              choose_bucket(predictor.variant_sizes(), static_cast<int>(slots.size())));

    int rows = 0;
    const auto want_map = testing::load_golden_tensor<float>(dir, "outputs.json", "traj_map",
                                                             Model::k_traj_map_elements, &rows);
    const auto want_agent = testing::load_golden_tensor<float>(dir, "outputs.json", "agent_probs",
                                                               Model::k_agent_probs_elements);
    const auto want_scene = testing::load_golden_tensor<float>(dir, "outputs.json", "scene_probs",
                                                               Model::k_scene_probs_elements);
    const auto info = nlohmann::json::parse(std::ifstream(dir / "info.json"));
    ASSERT_EQ(rows, info["agents"].get<int>());
    for (int m = 0; m < Model::kK; ++m) {
      worst_prob = std::max(worst_prob, std::fabs(double{scene[static_cast<size_t>(m)]} -
                                                  want_scene[static_cast<size_t>(m)]));
      if (m > 0) {
        EXPECT_GE(scene[static_cast<size_t>(m) - 1], scene[static_cast<size_t>(m)]);
      }
    }
    int checked = 0;
    for (int r = 0; r < rows; ++r) {
      const auto id = info["agent_ids"][static_cast<size_t>(r)].get<uint32_t>();
      const int slot = g.table->find(id);
      const auto it = std::find(slots.begin(), slots.end(), slot);
      ASSERT_NE(it, slots.end());
      const payload::AgentPrediction& a = out[static_cast<size_t>(it - slots.begin())];
      for (int m = 0; m < Model::kK; ++m) {
        const size_t pm = static_cast<size_t>(r) * Model::kK + static_cast<size_t>(m);
        worst_prob = std::max(
            worst_prob,
            std::fabs(double{a.modes[static_cast<size_t>(m)].probability} - want_agent[pm]));
        for (int t = 0; t < Model::kT_f; ++t) {
          const size_t at = (pm * Model::kT_f + static_cast<size_t>(t)) * 2;
          const payload::Point& p = a.modes[static_cast<size_t>(m)].points[static_cast<size_t>(t)];
          worst_traj = std::max({worst_traj, std::fabs(double{p.x} - want_map[at]),
                                 std::fabs(double{p.y} - want_map[at + 1])});
        }
      }
      ++checked;
    }
    EXPECT_EQ(checked, rows);
    // Every live track of a golden scene is present at its "now" step.
    EXPECT_EQ(predictor.counters().agents_coasting, slots.size() - static_cast<size_t>(rows));
  }
  EXPECT_LE(worst_traj, 1e-4) << "metres";
  EXPECT_LE(worst_prob, 1e-5);
  std::printf("raw golden scenes through builder + generated model: max abs %.2e m, %.2e prob\n",
              worst_traj, worst_prob);
}

}  // namespace
}  // namespace i2x::runtime
