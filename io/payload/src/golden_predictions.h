// Model outputs in the golden-file layout (the exporter's
// models/i2xtraj-rt/golden, or `i2x-rsu replay --dump-inputs DIR
// --dump-cycles ...`) as the encoder's input: one place for the payload's
// tests, its rate-distortion tool and its bench.
#pragma once

#include <array>
#include <filesystem>
#include <vector>

#include "i2x/payload/prediction_encoder.h"

namespace i2x::payload::testing {

// The committed model's K, T_f and N_max: the layout of traj_map and agent_probs.
constexpr int kGoldenModes = 6, kGoldenSteps = 50, kGoldenNMax = 256;

struct GoldenPredictions {
  std::vector<AgentPrediction> agents;  // every stored agent, as cars, in the file's order
  std::array<float, kMaxModes> scene_probabilities{};
};

// A golden scene (info.json) or a dumped cycle (cycle.json) with its
// outputs.json and inputs.json (agent_pose); false if `dir` holds neither.
bool load_golden_predictions(const std::filesystem::path& dir, GoldenPredictions* out);

}  // namespace i2x::payload::testing
