#include "golden_predictions.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "i2x/testing/golden_tensors.h"

namespace i2x::payload::testing {

namespace fs = std::filesystem;

bool load_golden_predictions(const fs::path& dir, GoldenPredictions* out) {
  const fs::path meta = fs::exists(dir / "info.json") ? dir / "info.json" : dir / "cycle.json";
  if (!fs::exists(meta) || !fs::exists(dir / "outputs.json")) return false;
  constexpr int k = kGoldenModes, t = kGoldenSteps, n_max = kGoldenNMax;
  const auto ids =
      nlohmann::json::parse(std::ifstream(meta))["agent_ids"].get<std::vector<uint32_t>>();
  int n = 0;
  const auto traj = i2x::testing::load_golden_tensor<float>(dir, "outputs.json", "traj_map",
                                                            n_max * k * t * 2, &n);
  const auto probs =
      i2x::testing::load_golden_tensor<float>(dir, "outputs.json", "agent_probs", n_max * k);
  const auto scene_probs =
      i2x::testing::load_golden_tensor<float>(dir, "outputs.json", "scene_probs", k);
  const auto pose =
      i2x::testing::load_golden_tensor<float>(dir, "inputs.json", "agent_pose", n_max * 4);
  *out = GoldenPredictions{};
  for (int a = 0; a < n; ++a) {
    AgentPrediction p;
    p.track_id = ids.at(static_cast<size_t>(a));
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
    out->agents.push_back(p);
  }
  for (int m = 0; m < k; ++m) out->scene_probabilities[static_cast<size_t>(m)] = scene_probs[m];
  return true;
}

}  // namespace i2x::payload::testing
