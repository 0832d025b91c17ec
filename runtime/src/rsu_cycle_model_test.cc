// The whole 10 Hz cycle with the generated model, on the committed demo
// recording's real inputs (perception CSV, the controller's CAN log, map JSON,
// traffic-light CSV): after the first cycle nothing allocates, and every
// cycle runs the model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "i2x/io/can_log_time_input.h"
#include "i2x/io/candump.h"
#include "i2x/io/dbc.h"
#include "i2x/runtime/cycle_clock.h"
#include "i2x/runtime/model_predictor.h"
#include "i2x/runtime/rsu_cycle.h"
#include "i2x/runtime/slowed_predictor.h"
#include "i2x/testing/allocation_counter.h"
#include "i2x/tracks/tracks_csv.h"
#include "i2xtraj_rt_sizes.h"

namespace i2x::runtime {
namespace {

namespace fs = std::filesystem;
const fs::path kSource(I2X_SOURCE_DIR);
const fs::path kDemo = kSource / "sim/sample/recordings/demo_medium_0_sparse_r0";

class CountingSink : public PayloadSink {
 public:
  bool send(std::span<const uint8_t> fragment) override {
    ++fragments;
    largest = std::max(largest, fragment.size());
    return true;
  }
  uint64_t fragments = 0;
  size_t largest = 0;
};

TEST(RsuCycleWithModel, WholeCyclesOnTheDemoRecordingDoNotAllocate) {
  std::string error;
  ModelCard card;
  ASSERT_TRUE(
      load_model_card((kSource / "models/i2xtraj-rt/model_card.json").string(), &card, &error))
      << error;
  SceneMap map;
  ASSERT_TRUE(load_map_json((kDemo / "map.json").string(), &map, &error)) << error;
  SignalHeadTable heads;
  ASSERT_TRUE(load_signal_heads_csv((kDemo / "traffic_lights.csv").string(), map, &heads, &error))
      << error;
  ModelPredictorParts<models::WithI2xTrajRtSizes<GeneratedModelPredictor>> parts;
  ASSERT_TRUE(make_model_predictor(card, map, heads, 256, &parts, &error)) << error;
  auto* model = parts.predictor.get();

  RsuCycleConfig config;
  config.tracks.capacity = 256;
  config.tracks.history_steps = card.sizes.t_h;
  config.tracks.max_missing_steps = card.sizes.t_h - 1;
  config.tracks.center = {map.center[0], map.center[1]};
  config.future_steps = card.sizes.t_f;
  config.deadline_ns = 3'600'000'000'000;  // the numbers, not this shared host's timing
  CountingSink sink;
  RsuCycle cycle(config, model, &sink);

  tracks::TracksCsvReplay replay;
  ASSERT_TRUE(replay.load((kDemo / "tracks_observed.csv").string(), &error)) << error;
  auto can = io::CandumpReplaySource::open((kDemo / "can.log").string(),
                                           io::ReplayPacing::kAsFastAsPossible, &error);
  ASSERT_TRUE(can) << error;
  const io::DbcParseResult dbc = io::load_dbc((kSource / "io/signal_controller.dbc").string());
  ASSERT_TRUE(dbc.dbc) << dbc.error;
  auto codec = io::SignalCanCodec::create(*dbc.dbc, &error);
  ASSERT_TRUE(codec) << error;
  io::CanLogTimeInput signals(&*can, std::move(*codec));

  io::SignalSnapshot snapshot;
  const auto step = [&](size_t i) {
    const tracks::TrackFrame& frame = replay.frame(i);
    const auto t_ns = static_cast<int64_t>(std::llround(frame.timestamp_s * 1e9));
    signals.poll_until(t_ns);
    signals.snapshot(t_ns, &snapshot);
    return cycle.run(frame, snapshot, static_cast<uint64_t>(t_ns / 1'000'000));
  };
  ASSERT_GE(replay.frame_count(), 40u);
  step(0);  // the first cycle: first use of every buffer
  uint64_t allocations = 0;
  int agents = 0;
  {
    testing::CountAllocations scope;
    for (size_t i = 1; i < 40; ++i) {
      const CycleResult r = step(i);
      EXPECT_TRUE(r.used_model) << "cycle " << i;
      agents = std::max(agents, r.agents);
    }
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0u) << "signal polling + ingest + scene + model + encode + send";
  EXPECT_EQ(cycle.counters().model_cycles, 40u);
  EXPECT_EQ(cycle.counters().encode_errors, 0u);
  EXPECT_GT(agents, 3);
  EXPECT_LE(sink.largest, 1200u);
  EXPECT_EQ(model->counters().index_errors, 0u);
  EXPECT_GT(model->last_frame().lights_on, 0) << "the CAN log's groups reach the light slots";
}

// The demo target of issue 18 with the real model and inputs, on a manual
// clock (1.5 ms a model run, the host's median): one 150 ms stall in cycle 300's
// model run costs at most 3 of the demo's 601 model cycles.
TEST(RsuCycleWithModel, OneStallOf150MsOnTheDemoCostsAtMostThreeModelCycles) {
#ifdef I2X_CROSS_TEST_BUILD
  GTEST_SKIP() << "the deadline policy is target-independent code on a manual clock; its 601 "
                  "model runs take minutes under qemu, so the host build runs it";
#endif
  std::string error;
  ModelCard card;
  ASSERT_TRUE(
      load_model_card((kSource / "models/i2xtraj-rt/model_card.json").string(), &card, &error))
      << error;
  SceneMap map;
  ASSERT_TRUE(load_map_json((kDemo / "map.json").string(), &map, &error)) << error;
  SignalHeadTable heads;
  ASSERT_TRUE(load_signal_heads_csv((kDemo / "traffic_lights.csv").string(), map, &heads, &error))
      << error;
  ModelPredictorParts<models::WithI2xTrajRtSizes<GeneratedModelPredictor>> parts;
  ASSERT_TRUE(make_model_predictor(card, map, heads, 256, &parts, &error)) << error;
  ManualClock clock;
  SlowedPredictor slowed(parts.predictor.get(), &clock, {stall_at(300, 150)}, 1'500'000);

  RsuCycleConfig config;
  config.tracks.capacity = 256;
  config.tracks.history_steps = card.sizes.t_h;
  config.tracks.max_missing_steps = card.sizes.t_h - 1;
  config.tracks.center = {map.center[0], map.center[1]};
  config.future_steps = card.sizes.t_f;
  config.deadline_ns = 100'000'000;  // host-x86_64's
  CountingSink sink;
  RsuCycle cycle(config, &slowed, &sink, &clock);

  tracks::TracksCsvReplay replay;
  ASSERT_TRUE(replay.load((kDemo / "tracks_observed.csv").string(), &error)) << error;
  ASSERT_EQ(replay.frame_count(), 601u);
  io::SignalSnapshot snapshot;  // the lights do not matter here
  for (size_t i = 0; i < replay.frame_count(); ++i) {
    slowed.set_cycle(i);
    cycle.run(replay.frame(i), snapshot, static_cast<uint64_t>(i) * 100);
  }
  EXPECT_EQ(slowed.runs_slowed(), 1u);
  EXPECT_GE(cycle.counters().model_cycles, 598u);
  EXPECT_EQ(cycle.deadline().counters().stalls, 1u);
  EXPECT_EQ(cycle.deadline().counters().slowdowns, 0u);
}

}  // namespace
}  // namespace i2x::runtime
