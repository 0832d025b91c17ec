// Bytes per agent and reconstruction error of the payload on the committed
// model's real output: every golden scene of models/i2xtraj-rt (the exporter's
// torch outputs: K = 6 modes x 50 points per agent) through the encoder and the
// verifying receiver. Prints the numbers the payload README quotes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <vector>

#include "golden_predictions.h"
#include "i2x/payload/prediction_encoder.h"
#include "i2x/payload/prediction_receiver.h"

namespace i2x::payload {
namespace {

namespace fs = std::filesystem;
const fs::path kGolden = fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden";

using Scene = testing::GoldenPredictions;

Scene load_scene(const fs::path& dir) {
  Scene s;
  EXPECT_TRUE(testing::load_golden_predictions(dir, &s)) << dir;
  return s;
}

class ModelOutput : public ::testing::TestWithParam<PathCoding> {};

TEST_P(ModelOutput, EncodesEveryGoldenSceneWithinResolution) {
  ASSERT_TRUE(fs::exists(kGolden)) << kGolden;
  EncoderConfig config;  // K = 6, T_f = 50, 0.1 m, MTU 1200
  config.coding = GetParam();
  config.cycle_byte_budget = 64 * 1200;
  PredictionEncoder encoder(config);
  ASSERT_TRUE(encoder.ok());
  int scenes = 0;
  size_t agents = 0, bytes = 0, points = 0;
  double max_error = 0.0, sum_error = 0.0;
  for (const auto& entry : fs::directory_iterator(kGolden)) {
    if (!entry.is_directory()) continue;
    const Scene scene = load_scene(entry.path());
    PredictionFrame frame;
    frame.cycle = static_cast<uint32_t>(scenes);
    frame.scene_probabilities = scene.scene_probabilities;
    frame.agents = scene.agents;
    EncodeStats stats;
    ASSERT_EQ(encoder.encode(frame, &stats), EncodeError::kOk) << entry.path();
    ASSERT_EQ(stats.agents_sent, static_cast<int>(scene.agents.size())) << entry.path();
    std::map<uint32_t, ReceivedAgent> got;
    PredictionReceiver receiver({}, [&](const ReceivedCycle& c) {
      for (const ReceivedAgent& a : c.agents) got[a.track_id] = a;
    });
    for (int f = 0; f < encoder.fragment_count(); ++f) {
      EXPECT_LE(encoder.fragment(f).size(), config.mtu);
      EXPECT_EQ(receiver.accept(encoder.fragment(f), 0), FragmentStatus::kAccepted);
    }
    ASSERT_EQ(got.size(), scene.agents.size()) << entry.path();
    for (const AgentPrediction& a : scene.agents) {
      const ReceivedAgent& r = got.at(a.track_id);
      ASSERT_EQ(r.num_modes, 6);
      for (int m = 0; m < r.num_modes; ++m) {
        const ReceivedMode& rm = r.modes[static_cast<size_t>(m)];
        const ModePrediction& sent = a.modes[static_cast<size_t>(rm.scene)];
        ASSERT_EQ(rm.stride, 1);
        for (int j = 0; j < rm.num_points; ++j) {
          const Point& p = sent.points[static_cast<size_t>(j)];
          const Point& q = rm.points[static_cast<size_t>(j)];
          const double e = std::hypot(double{p.x} - q.x, double{p.y} - q.y);
          max_error = std::max(max_error, e);
          sum_error += e;
          ++points;
        }
      }
    }
    agents += scene.agents.size();
    bytes += stats.bytes;
    ++scenes;
  }
  ASSERT_GE(scenes, 8);
  const double mean_error = sum_error / static_cast<double>(points);
  std::printf(
      "payload (%s) on model output: %d golden scenes, %zu agents, %.0f bytes/agent (K=6, "
      "T_f=50, 0.1 m), reconstruction error max %.4f m, mean %.4f m\n",
      path_coding_name(GetParam()), scenes, agents,
      static_cast<double>(bytes) / static_cast<double>(agents), max_error, mean_error);
  EXPECT_LE(max_error, 0.05 * std::sqrt(2.0) + 1e-4);  // half a unit per axis
}

INSTANTIATE_TEST_SUITE_P(Codings, ModelOutput,
                         ::testing::Values(PathCoding::kModes, PathCoding::kCurve),
                         [](const auto& info) {
                           return std::string(path_coding_name(info.param));
                         });

}  // namespace
}  // namespace i2x::payload
