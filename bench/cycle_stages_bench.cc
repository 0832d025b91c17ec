// The runtime's cycle stage by stage, single thread, float: track ingest,
// scene build (the model's frame stage), the generated model, decode, payload
// encode. N agents (16, 64, 128, 256) move through the committed demo
// intersection (its map JSON and signal heads); every agent has a full
// T_h-step history. The generated N_max = 256 model costs the same whatever N
// is; the N-sized variants change that.
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "i2x/payload/prediction_encoder.h"
#include "i2x/runtime/model_binding.h"
#include "i2x/runtime/model_predictor.h"
#include "i2x/runtime/scene_builder.h"
#include "i2x/runtime/signal_heads.h"
#include "i2x/runtime/track_table.h"
#include "i2xtraj_rt_sizes.h"

namespace {

namespace fs = std::filesystem;
using namespace i2x;
using Model = models::I2xTrajRt;
// The runtime's predictor: every generated size, the smallest that holds the agents.
using Predictor = models::WithI2xTrajRtSizes<runtime::GeneratedModelPredictor>;

const fs::path kSource(I2X_SOURCE_DIR);
const fs::path kDemo = kSource / "sim/sample/recordings/demo_medium_0_sparse_r0";

// Agents on the four approaches, driving towards the centre at 8 m/s.
tracks::TrackFrame crowd(int n, int step) {
  tracks::TrackFrame f;
  f.num_tracks = n;
  for (int i = 0; i < n; ++i) {
    tracks::Track& t = f.tracks[static_cast<size_t>(i)];
    const float arm = 1.5707964f * static_cast<float>(i % 4);
    const float along = 20.0f + 2.5f * static_cast<float>(i / 4) - 0.8f * static_cast<float>(step);
    const float lane = 1.6f + 3.25f * static_cast<float>((i / 4) % 3);
    t.id = static_cast<uint32_t>(1000 + i);
    t.type = payload::AgentType::kCar;
    t.x = std::cos(arm) * along - std::sin(arm) * lane;
    t.y = std::sin(arm) * along + std::cos(arm) * lane;
    t.theta = arm + 3.1415927f;
    t.v_x = -8.0f * std::cos(arm);
    t.v_y = -8.0f * std::sin(arm);
    t.length = 4.6f;
    t.width = 1.8f;
  }
  return f;
}

struct Setup {
  runtime::ModelCard card;
  runtime::SceneMap map;
  runtime::SignalHeadTable heads;
  // The scene builder, the head states and the predictor, as the app starts them.
  runtime::ModelPredictorParts<Predictor> model;
  std::unique_ptr<runtime::TrackTable> table;
  std::vector<tracks::TrackFrame> frames;
  io::SignalSnapshot signals;

  explicit Setup(int n) {
    std::string error;
    if (!runtime::load_model_card((kSource / "models/i2xtraj-rt/model_card.json").string(), &card,
                                  &error) ||
        !runtime::load_map_json((kDemo / "map.json").string(), &map, &error) ||
        !runtime::load_signal_heads_csv((kDemo / "traffic_lights.csv").string(), map, &heads,
                                        &error) ||
        !runtime::make_model_predictor(card, map, heads, card.sizes.n_max, &model, &error)) {
      throw std::runtime_error(error);
    }
    runtime::TrackTableConfig tc;
    tc.capacity = card.sizes.n_max;
    tc.history_steps = card.sizes.t_h;
    tc.max_missing_steps = card.sizes.t_h - 1;
    table = std::make_unique<runtime::TrackTable>(tc);
    for (int s = 0; s < card.sizes.t_h; ++s) frames.push_back(crowd(n, s));
    for (const auto& f : frames) ingest(f);
    signals.controller_stale = false;
    for (int g = 0; g < 16; ++g) {
      io::SignalGroupState& s = signals.groups[static_cast<size_t>(g)];
      s.group_id = static_cast<uint8_t>(g + 1);
      s.color = g % 2 ? io::SignalColor::kGreen : io::SignalColor::kRed;
      s.likely_end_s = 12.0f;
    }
    model.heads->update(signals);
  }
  void ingest(const tracks::TrackFrame& f) {
    table->begin_step();
    for (int i = 0; i < f.num_tracks; ++i) table->observe(f.tracks[static_cast<size_t>(i)]);
    table->end_step();
  }
};

void BM_TrackIngest(benchmark::State& state) {
  Setup s(static_cast<int>(state.range(0)));
  size_t i = 0;
  for (auto _ : state) {
    s.ingest(s.frames[i++ % s.frames.size()]);
    benchmark::ClobberMemory();
  }
  state.counters["agents"] = static_cast<double>(state.range(0));
}

void BM_SceneBuild(benchmark::State& state) {
  Setup s(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    const runtime::FrameStats f =
        s.model.builder->build_frame(*s.table, s.model.heads->lights(), s.card.sizes.n_max);
    benchmark::DoNotOptimize(f);
    benchmark::ClobberMemory();
  }
  state.counters["agents"] = static_cast<double>(state.range(0));
}

void BM_ModelRun(benchmark::State& state) {
  Setup s(static_cast<int>(state.range(0)));
  auto model = std::make_unique<Model>();
  auto scratch = std::make_unique<Model::Workspace>();
  const runtime::SceneBuilder& b = *s.model.builder;
  model->init(runtime::bind_map_inputs<Model>(b), scratch->bytes);
  s.model.builder->build_frame(*s.table, s.model.heads->lights(), s.card.sizes.n_max);
  std::vector<float> traj_map(Model::k_traj_map_elements), traj_local(Model::k_traj_local_elements),
      agent_probs(Model::k_agent_probs_elements), scene_probs(Model::k_scene_probs_elements);
  std::vector<int64_t> mode_order(Model::k_mode_order_elements);
  const Model::Inputs in = runtime::bind_cycle_inputs<Model>(b);
  const Model::Outputs out{.traj_map = traj_map.data(),
                           .traj_local = traj_local.data(),
                           .agent_probs = agent_probs.data(),
                           .scene_probs = scene_probs.data(),
                           .mode_order = mode_order.data()};
  for (auto _ : state) {
    model->run(in, out, scratch->bytes);
    benchmark::ClobberMemory();
  }
  state.counters["agents"] = static_cast<double>(state.range(0));
  state.counters["N_max"] = static_cast<double>(Model::kN_max);
}

// Scene build + model + decode, as the cycle's predict stage runs them.
void BM_PredictStage(benchmark::State& state) {
  Setup s(static_cast<int>(state.range(0)));
  Predictor* predictor = s.model.predictor.get();
  std::vector<int> slots(s.table->live_slots().begin(), s.table->live_slots().end());
  std::vector<payload::AgentPrediction> out(slots.size());
  std::array<float, payload::kMaxModes> scene{};
  const runtime::PredictionRequest request{s.table.get(), slots, &s.signals};
  for (auto _ : state) {
    benchmark::DoNotOptimize(predictor->predict(request, out, scene));
    benchmark::ClobberMemory();
  }
  state.counters["agents"] = static_cast<double>(state.range(0));
}

void BM_Encode(benchmark::State& state) {
  Setup s(static_cast<int>(state.range(0)));
  Predictor* predictor = s.model.predictor.get();
  std::vector<int> slots(s.table->live_slots().begin(), s.table->live_slots().end());
  std::vector<payload::AgentPrediction> agents(slots.size());
  std::array<float, payload::kMaxModes> scene{};
  const runtime::PredictionRequest request{s.table.get(), slots, &s.signals};
  predictor->predict(request, agents, scene);
  for (size_t i = 0; i < slots.size(); ++i) {
    const runtime::TrackStep* now = s.table->newest(slots[i]);
    agents[i].track_id = s.table->track_id(slots[i]);
    agents[i].type = s.table->type(slots[i]);
    agents[i].pose.position = {now->motion.position.x, now->motion.position.y};
    agents[i].pose.heading_rad = now->heading;
  }
  payload::EncoderConfig config;
  payload::PredictionEncoder encoder(config);
  payload::PredictionFrame frame;
  frame.scene_probabilities = scene;
  frame.signal = &s.signals;
  frame.agents = agents;
  payload::EncodeStats stats;
  for (auto _ : state) {
    benchmark::DoNotOptimize(encoder.encode(frame, &stats));
  }
  state.counters["agents"] = static_cast<double>(state.range(0));
  state.counters["fragments"] = stats.fragments;
  state.counters["bytes"] = static_cast<double>(stats.bytes);
  state.counters["agents_sent"] = stats.agents_sent;
}

#define I2X_AGENTS ->Arg(16)->Arg(64)->Arg(128)->Arg(256)->Unit(benchmark::kMicrosecond)
BENCHMARK(BM_TrackIngest) I2X_AGENTS;
BENCHMARK(BM_SceneBuild) I2X_AGENTS;
BENCHMARK(BM_ModelRun)->Arg(16)->Arg(256)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PredictStage)->Arg(16)->Arg(256)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Encode) I2X_AGENTS;

}  // namespace

BENCHMARK_MAIN();
