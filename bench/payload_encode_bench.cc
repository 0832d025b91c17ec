// Payload encode + fragment of one cycle of 256 agents (K = 6, T_f = 50), per
// coding and byte budget. The agents are the committed model's golden outputs
// (models/i2xtraj-rt/golden: the 8 scenes' agents) tiled to 256, each copy moved 300 m further out
// so the priority order and the detail levels are what a real cycle sees. Budgets: the default 16 x
// 1200 B, 8 x 1200 B (forces every level and drops), 64 x 1200 B (every agent at L0). BM_CurveAgent
// is one agent's stream at each detail level.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <vector>

#include "curve_coding.h"
#include "golden_predictions.h"
#include "i2x/payload/prediction_encoder.h"

namespace {

namespace fs = std::filesystem;
using namespace i2x::payload;

constexpr int kModes = testing::kGoldenModes, kSteps = testing::kGoldenSteps;

void load_scene(const fs::path& dir, std::vector<AgentPrediction>* out) {
  testing::GoldenPredictions g;
  if (testing::load_golden_predictions(dir, &g))
    out->insert(out->end(), g.agents.begin(), g.agents.end());
}

// The golden agents tiled to `count`.
const std::vector<AgentPrediction>& golden_agents(size_t count) {
  static const std::vector<AgentPrediction> agents = [count] {
    std::vector<AgentPrediction> golden;
    std::vector<fs::path> dirs;
    for (const auto& e :
         fs::directory_iterator(fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden")) {
      if (e.is_directory()) dirs.push_back(e.path());
    }
    std::sort(dirs.begin(), dirs.end());
    for (const fs::path& d : dirs) load_scene(d, &golden);
    std::vector<AgentPrediction> out;
    for (size_t i = 0; i < count && !golden.empty(); ++i) {
      AgentPrediction a = golden[i % golden.size()];
      const auto copy = static_cast<float>(i / golden.size());
      const float dx = 300.0f * copy;
      a.track_id = static_cast<uint32_t>(i + 1);
      a.pose.position.x += dx;
      for (ModePrediction& m : a.modes) {
        for (Point& p : m.points) p.x += dx;
      }
      out.push_back(a);
    }
    return out;
  }();
  return agents;
}

PredictionFrame frame_of(const std::vector<AgentPrediction>& agents) {
  PredictionFrame f;
  f.cycle = 1;
  f.time_ms = 1'765'000'000'000ull;
  for (int k = 0; k < kModes; ++k) f.scene_probabilities[static_cast<size_t>(k)] = 1.0f / kModes;
  f.agents = agents;
  return f;
}

// Args: coding (0 modes, 1 curve), budget in 1200-byte fragments.
void BM_Encode256(benchmark::State& state) {
  const auto& agents = golden_agents(256);
  EncoderConfig config;
  config.coding = state.range(0) == 0 ? PathCoding::kModes : PathCoding::kCurve;
  config.cycle_byte_budget = static_cast<size_t>(state.range(1)) * config.mtu;
  PredictionEncoder encoder(config);
  const PredictionFrame frame = frame_of(agents);
  EncodeStats stats;
  for (auto _ : state) {
    encoder.encode(frame, &stats);
    benchmark::DoNotOptimize(stats.bytes);
  }
  state.counters["sent"] = stats.agents_sent;
  state.counters["L0"] = stats.agents_at_level[0];
  state.counters["L1"] = stats.agents_at_level[1];
  state.counters["L2"] = stats.agents_at_level[2];
  state.counters["L3"] = stats.agents_at_level[3];
  state.counters["bytes"] = static_cast<double>(stats.bytes);
}
BENCHMARK(BM_Encode256)
    ->ArgNames({"curve", "budget"})
    ->Args({0, 32})
    ->Args({1, 16})
    ->Args({1, 8})
    ->Args({1, 64})
    ->Unit(benchmark::kMillisecond);

// One agent's Curve stream at detail level (modes, stride) of the README.
void BM_CurveAgent(benchmark::State& state) {
  const auto& agents = golden_agents(256);
  const int n_modes = static_cast<int>(state.range(0));
  const int stride = static_cast<int>(state.range(1));
  curve::Basis basis;
  curve::make_basis(kSteps / stride, &basis);
  std::array<uint8_t, curve::kMaxBytes> out{};
  size_t i = 0, bytes = 0;
  for (auto _ : state) {
    const AgentPrediction& a = agents[i++ % agents.size()];  // the tiled copies too
    curve::AgentInput in;
    in.origin_x_mm = int64_t{std::lround(a.pose.position.x * 100.0f)} * 10;
    in.origin_y_mm = int64_t{std::lround(a.pose.position.y * 100.0f)} * 10;
    in.stride = stride;
    in.n_points = kSteps / stride;
    in.n_modes = n_modes;
    for (int m = 0; m < n_modes; ++m) {
      in.modes[static_cast<size_t>(m)] = {
          m, 100, &a.modes[static_cast<size_t>(m)].points[static_cast<size_t>(stride - 1)], stride};
    }
    bytes += curve::encode_agent(in, out, &basis);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["bytes/agent"] =
      static_cast<double>(bytes) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_CurveAgent)
    ->ArgNames({"modes", "stride"})
    ->Args({6, 1})
    ->Args({3, 1})
    ->Args({3, 2})
    ->Args({1, 5})
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
