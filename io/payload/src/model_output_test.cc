// Bytes per agent and reconstruction error of the payload on the committed
// model's real output: every golden scene of models/i2xtraj-rt (the exporter's
// torch outputs: K = 6 modes x 50 points per agent) through the encoder and the
// verifying receiver. Prints the numbers the payload README quotes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <vector>

#include "i2x/payload/prediction_encoder.h"
#include "i2x/payload/prediction_receiver.h"
#include "i2x/testing/golden_tensors.h"

namespace i2x::payload {
namespace {

namespace fs = std::filesystem;
const fs::path kGolden = fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden";

struct Scene {
  std::vector<AgentPrediction> agents;
  std::array<float, kMaxModes> scene_probabilities{};
};

Scene load_scene(const fs::path& dir) {
  const auto info = nlohmann::json::parse(std::ifstream(dir / "info.json"));
  constexpr int k = 6, t = 50, n_max = 256;  // the committed model's K, T_f, N_max
  int n = 0;
  const auto traj =
      testing::load_golden_tensor<float>(dir, "outputs.json", "traj_map", n_max * k * t * 2, &n);
  const auto probs =
      testing::load_golden_tensor<float>(dir, "outputs.json", "agent_probs", n_max * k);
  const auto scene_probs =
      testing::load_golden_tensor<float>(dir, "outputs.json", "scene_probs", k);
  const auto pose = testing::load_golden_tensor<float>(dir, "inputs.json", "agent_pose", n_max * 4);
  Scene s;
  const auto ids = info["agent_ids"].get<std::vector<uint32_t>>();
  for (int a = 0; a < n; ++a) {
    AgentPrediction p;
    p.track_id = ids[static_cast<size_t>(a)];
    p.type = AgentType::kCar;
    const float* q = &pose[static_cast<size_t>(a) * 4];
    p.pose.position = {q[0], q[1]};
    p.pose.heading_rad = std::atan2(q[3], q[2]);
    for (int m = 0; m < k; ++m) {
      p.modes[static_cast<size_t>(m)].probability = probs[static_cast<size_t>(a * k + m)];
      for (int j = 0; j < t; ++j) {
        const float* xy = &traj[((static_cast<size_t>(a) * k + m) * t + j) * 2];
        p.modes[static_cast<size_t>(m)].points[static_cast<size_t>(j)] = {xy[0], xy[1]};
      }
    }
    s.agents.push_back(p);
  }
  for (int m = 0; m < k; ++m) s.scene_probabilities[static_cast<size_t>(m)] = scene_probs[m];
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
