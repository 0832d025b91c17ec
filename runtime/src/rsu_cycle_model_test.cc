// The whole 10 Hz cycle with the generated model (float and fixed point), on
// the committed demo recording's real inputs (perception CSV, the controller's
// CAN log, map JSON, traffic-light CSV): after the first cycle nothing
// allocates, and every cycle runs the model; bad track values saturate at
// the fixed-point model's boundary and are counted.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>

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
#ifdef I2X_HAVE_I2XTRAJ_RT_FIXED
#include "i2xtraj_rt_fixed_sizes.h"
#endif

namespace i2x::runtime {
namespace {

namespace fs = std::filesystem;
const fs::path kSource(I2X_SOURCE_DIR);
const fs::path kDemo = kSource / "sim/sample/recordings/demo_medium_0_sparse_r0";
// The fixed-point model's scalar reference kernels are slow under qemu: the
// cross builds compare fewer cycles (the same bits as the host's).
#ifdef I2X_CROSS_TEST_BUILD
constexpr size_t kFixedCycles = 10;
#else
constexpr size_t kFixedCycles = 30;
#endif
template <class P>
constexpr size_t kWholeCycles = P::kFixedPoint ? kFixedCycles + 10 : 40;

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

using FloatModel = models::WithI2xTrajRtSizes<GeneratedModelPredictor>;
#ifdef I2X_HAVE_I2XTRAJ_RT_FIXED
using FixedModel = models::WithI2xTrajRtFixedSizes<GeneratedModelPredictor>;
using BothModels = ::testing::Types<FloatModel, FixedModel>;
#else
using BothModels = ::testing::Types<FloatModel>;
#endif
struct NumericName {
  template <class P>
  static std::string GetName(int) {
    return P::kFixedPoint ? "Fixed" : "Float";
  }
};

// The demo recording's inputs through the whole cycle with model P (the float
// or the fixed-point predictor over every generated size).
template <class P>
struct DemoCycle {
  void open() {
    std::string error;
    ASSERT_TRUE(
        load_model_card((kSource / "models/i2xtraj-rt/model_card.json").string(), &card, &error))
        << error;
    SceneMap map;
    ASSERT_TRUE(load_map_json((kDemo / "map.json").string(), &map, &error)) << error;
    SignalHeadTable heads;
    ASSERT_TRUE(load_signal_heads_csv((kDemo / "traffic_lights.csv").string(), map, &heads, &error))
        << error;
    ASSERT_TRUE(make_model_predictor(card, map, heads, 256, &parts, &error)) << error;
    model = parts.predictor.get();

    RsuCycleConfig config;
    config.tracks.capacity = 256;
    config.tracks.history_steps = card.sizes.t_h;
    config.tracks.max_missing_steps = card.sizes.t_h - 1;
    config.tracks.center = {map.center[0], map.center[1]};
    config.future_steps = card.sizes.t_f;
    config.deadline_ns = 3'600'000'000'000;  // the numbers, not this shared host's timing
    cycle = std::make_unique<RsuCycle>(config, model, &sink);

    ASSERT_TRUE(replay.load((kDemo / "tracks_observed.csv").string(), &error)) << error;
    can = io::CandumpReplaySource::open((kDemo / "can.log").string(),
                                        io::ReplayPacing::kAsFastAsPossible, &error);
    ASSERT_TRUE(can) << error;
    const io::DbcParseResult dbc = io::load_dbc((kSource / "io/signal_controller.dbc").string());
    ASSERT_TRUE(dbc.dbc) << dbc.error;
    auto codec = io::SignalCanCodec::create(*dbc.dbc, &error);
    ASSERT_TRUE(codec) << error;
    signals = std::make_unique<io::CanLogTimeInput>(&*can, std::move(*codec));
  }

  // One cycle on `frame` (the recording's frame i, or a changed copy of it).
  CycleResult step(const tracks::TrackFrame& frame) {
    const auto t_ns = static_cast<int64_t>(std::llround(frame.timestamp_s * 1e9));
    signals->poll_until(t_ns);
    signals->snapshot(t_ns, &snapshot);
    return cycle->run(frame, snapshot, static_cast<uint64_t>(t_ns / 1'000'000));
  }
  CycleResult step(size_t i) {
    replay.copy_frame(i, &recorded);
    return step(recorded);
  }

  // The predictions of the last cycle, rows x K x T_f x 2 (the model's rows).
  std::span<const float> traj() const {
    return model->traj_map().first(static_cast<size_t>(model->last_frame().agents) *
                                   static_cast<size_t>(card.sizes.k * card.sizes.t_f * 2));
  }

  ModelCard card;
  ModelPredictorParts<P> parts;
  P* model = nullptr;
  CountingSink sink;
  std::unique_ptr<RsuCycle> cycle;
  tracks::TracksCsvReplay replay;
  tracks::TrackFrame recorded;  // step(i)'s copy of frame i
  std::optional<io::CandumpReplaySource> can;
  std::unique_ptr<io::CanLogTimeInput> signals;
  io::SignalSnapshot snapshot;
};

template <class P>
class RsuCycleWithModel : public ::testing::Test, public DemoCycle<P> {
 protected:
  void SetUp() override { this->open(); }
};
TYPED_TEST_SUITE(RsuCycleWithModel, BothModels, NumericName);

TYPED_TEST(RsuCycleWithModel, WholeCyclesOnTheDemoRecordingDoNotAllocate) {
  auto& cycle = *this->cycle;
  constexpr size_t kCycles = kWholeCycles<TypeParam>;
  ASSERT_GE(this->replay.frame_count(), kCycles);
  this->step(0);  // the first cycle: first use of every buffer
  uint64_t allocations = 0;
  int agents = 0;
  {
    testing::CountAllocations scope;
    for (size_t i = 1; i < kCycles; ++i) {
      const CycleResult r = this->step(i);
      EXPECT_TRUE(r.used_model) << "cycle " << i;
      agents = std::max(agents, r.agents);
    }
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0u) << "signal polling + ingest + scene + model + encode + send";
  EXPECT_EQ(cycle.counters().model_cycles, kCycles);
  EXPECT_EQ(cycle.counters().encode_errors, 0u);
  EXPECT_GT(agents, 3);
  EXPECT_LE(this->sink.largest, 1200u);
  EXPECT_EQ(this->model->counters().index_errors, 0u);
  EXPECT_GT(this->model->last_frame().lights_on, 0) << "the CAN log's groups reach the light slots";
  if (!TypeParam::kFixedPoint) {
    EXPECT_EQ(this->model->counters().saturated_inputs, 0u);
  }
}

// Untrusted track values through the whole cycle: a NaN or infinite track is
// refused by the track table (counted); finite values far beyond anything the
// model was calibrated on (a 1 km long car at 10 km/s, a speed near FLT_MAX,
// whose features overflow to inf in the scene builder) reach the model, whose
// fixed-point boundary saturates and counts them. Nothing traps (UBSan in
// host-debug-asan), nothing allocates, the outputs stay finite.
#ifdef I2X_HAVE_I2XTRAJ_RT_FIXED
// The fixed-point model in the cycle, cycle after cycle, against the float
// one on the same inputs: each of its outputs must stay near the float's on
// every cycle, not only on the first run after init() (which the golden test
// checks). Per agent and mode, the nearest float mode (two close scene
// probabilities may swap between the paths); bounds: twice the golden
// bounds of I2xTrajRtFixedGolden (mean 5.6 cm over all points), measured
// here: see the printed line.
TEST(RsuCycleFixedVsFloat, EveryCycleStaysNearTheFloatModel) {
  DemoCycle<FloatModel> flt;
  DemoCycle<FixedModel> fixed;
  flt.open();
  fixed.open();
  ASSERT_FALSE(::testing::Test::HasFatalFailure());
  const size_t k = static_cast<size_t>(flt.card.sizes.k);
  const size_t points = static_cast<size_t>(flt.card.sizes.t_f);
  double sum = 0.0, worst_cycle = 0.0, worst_prob = 0.0;
  int counted = 0;
  constexpr size_t kCycles = kFixedCycles;
  for (size_t i = 0; i < kCycles; ++i) {
    ASSERT_TRUE(flt.step(i).used_model);
    ASSERT_TRUE(fixed.step(i).used_model);
    const auto a = fixed.traj(), b = flt.traj();
    ASSERT_EQ(a.size(), b.size()) << "cycle " << i;
    const size_t rows = a.size() / (k * points * 2);
    double cycle_sum = 0.0;
    for (size_t r = 0; r < rows; ++r) {
      for (size_t m = 0; m < k; ++m) {
        double best = 1e30;
        for (size_t j = 0; j < k; ++j) {
          double e = 0.0;
          for (size_t t = 0; t < points; ++t) {
            const size_t p = ((r * k + m) * points + t) * 2, q = ((r * k + j) * points + t) * 2;
            e += std::hypot(a[p] - b[q], a[p + 1] - b[q + 1]);
          }
          best = std::min(best, e / static_cast<double>(points));
        }
        cycle_sum += best;
      }
    }
    const double cycle_mean = cycle_sum / static_cast<double>(rows * k);
    worst_cycle = std::max(worst_cycle, cycle_mean);
    sum += cycle_mean;
    ++counted;
    for (size_t m = 0; m < k; ++m) {
      worst_prob = std::max(worst_prob, static_cast<double>(std::abs(fixed.model->scene_probs()[m] -
                                                                     flt.model->scene_probs()[m])));
    }
  }
  std::printf(
      "fixed vs float over %d demo cycles: mean %.4f m, worst cycle %.4f m, worst scene "
      "probability %.4f\n",
      counted, sum / counted, worst_cycle, worst_prob);
  EXPECT_LE(sum / counted, 2 * 0.056);
  EXPECT_LE(worst_cycle, 2 * 0.108);
  EXPECT_LE(worst_prob, 0.1);
}

// The map's boundary in init(): a clean map saturates nothing there
// (saturated_map_inputs stays 0; the builder's geometry is normalised, so a
// finite map stays in range), and a lane point that is not a number is a
// clear start-up error naming the lane, not a map cut from garbage.
TEST(RsuCycleFixedMap, CleanMapSaturatesNothingAndANonFiniteLaneIsRefused) {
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
  ModelPredictorParts<FixedModel> clean;
  ASSERT_TRUE(make_model_predictor(card, map, heads, 256, &clean, &error)) << error;
  EXPECT_EQ(clean.predictor->counters().saturated_map_inputs, 0u);
  ASSERT_FALSE(map.lanes.empty());
  map.lanes.front().centerline.back()[0] = std::numeric_limits<double>::quiet_NaN();
  ModelPredictorParts<FixedModel> bad;
  EXPECT_FALSE(make_model_predictor(card, map, heads, 256, &bad, &error));
  EXPECT_NE(error.find("lane '" + map.lanes.front().id + "'"), std::string::npos) << error;
  EXPECT_NE(error.find("not finite"), std::string::npos) << error;
}

using RsuCycleWithFixedModel = RsuCycleWithModel<FixedModel>;
TEST_F(RsuCycleWithFixedModel, NanInfAndOutOfRangeTracksSaturateAndAreCounted) {
  auto& cycle = *this->cycle;
  constexpr size_t kClean = kFixedCycles / 3 + 2, kBad = 4;  // 12 (host) or 5 clean cycles
  for (size_t i = 0; i < kClean; ++i) ASSERT_TRUE(this->step(i).used_model);
  const uint64_t saturated_clean = this->model->counters().saturated_inputs;
  const uint64_t rejected_clean = cycle.tracks().counters().rejected_non_finite;
  const float inf = std::numeric_limits<float>::infinity();
  tracks::TrackFrame bad;
  uint64_t allocations = 0;
  for (size_t i = kClean; i < kClean + kBad; ++i) {
    this->replay.copy_frame(i, &bad);
    ASSERT_GE(bad.num_tracks, 6);
    bad.tracks[0].x = std::numeric_limits<float>::quiet_NaN();
    bad.tracks[1].theta = inf;
    bad.tracks[2].v_y = -inf;
    bad.tracks[3].length = 1000.0f;
    bad.tracks[3].width = -500.0f;
    bad.tracks[4].v_x = 1e4f;
    bad.tracks[5].v_x = 3e38f;
    bad.tracks[5].v_y = -3e38f;
    testing::CountAllocations scope;
    const CycleResult r = this->step(bad);
    allocations += scope.count();
    EXPECT_TRUE(r.used_model) << "cycle " << i;
    const int rows = this->model->last_frame().agents;
    ASSERT_GT(rows, 0);
    const size_t k = static_cast<size_t>(this->card.sizes.k);
    const size_t tf = static_cast<size_t>(this->card.sizes.t_f);
    for (const float v : this->model->traj_map().first(static_cast<size_t>(rows) * k * tf * 2)) {
      ASSERT_TRUE(std::isfinite(v)) << "cycle " << i;
    }
    for (const float v : this->model->agent_probs().first(static_cast<size_t>(rows) * k)) {
      ASSERT_TRUE(std::isfinite(v)) << "cycle " << i;
    }
    for (const float v : this->model->scene_probs()) ASSERT_TRUE(std::isfinite(v));
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(cycle.tracks().counters().rejected_non_finite - rejected_clean, 3 * kBad);
  EXPECT_GT(this->model->counters().saturated_inputs, saturated_clean)
      << "the out-of-range tracks reach the model's boundary and saturate there";
  EXPECT_EQ(this->model->counters().index_errors, 0u);
  // And the cycle goes on: clean frames run the model again.
  for (size_t i = kClean + kBad; i < kClean + kBad + 2; ++i) {
    EXPECT_TRUE(this->step(i).used_model) << "cycle " << i;
  }
  EXPECT_EQ(cycle.counters().model_cycles, kClean + kBad + 2);
  std::printf(
      "saturated inputs: %llu in %zu clean cycles, %llu more from %zu bad ones on (their "
      "values stay in the history)\n",
      static_cast<unsigned long long>(saturated_clean), kClean,
      static_cast<unsigned long long>(this->model->counters().saturated_inputs - saturated_clean),
      kBad);
}
#endif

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
  tracks::TrackFrame frame;
  for (size_t i = 0; i < replay.frame_count(); ++i) {
    slowed.set_cycle(i);
    replay.copy_frame(i, &frame);
    cycle.run(frame, snapshot, static_cast<uint64_t>(i) * 100);
  }
  EXPECT_EQ(slowed.runs_slowed(), 1u);
  EXPECT_GE(cycle.counters().model_cycles, 598u);
  EXPECT_EQ(cycle.deadline().counters().stalls, 1u);
  EXPECT_EQ(cycle.deadline().counters().slowdowns, 0u);
}

}  // namespace
}  // namespace i2x::runtime
