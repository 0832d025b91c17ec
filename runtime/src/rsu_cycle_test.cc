#include "i2x/runtime/rsu_cycle.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>
#include <vector>

#include "i2x/payload/prediction_receiver.h"
#include "i2x/runtime/cycle_clock.h"
#include "i2x/runtime/slowed_predictor.h"
#include "i2x/testing/allocation_counter.h"

namespace i2x::runtime {
namespace {

// Keeps the fragments of the last cycle in preallocated storage.
class RecordingSink : public PayloadSink {
 public:
  RecordingSink() {
    for (auto& f : fragments_) f.reserve(payload::kMaxMtu);
  }
  bool send(std::span<const uint8_t> fragment) override {
    if (count_ == fragments_.size()) return false;
    fragments_[count_].assign(fragment.begin(), fragment.end());
    ++count_;
    return true;
  }
  void clear() { count_ = 0; }
  std::span<const std::vector<uint8_t>> fragments() const { return {fragments_.data(), count_}; }

 private:
  std::array<std::vector<uint8_t>, payload::kMaxFragments> fragments_;
  size_t count_ = 0;
};

// Two modes: straight ahead at the reported speed, and standing still. Can be
// told to be slow or to fail, to exercise the fallback.
class TwoModePredictor : public Predictor {
 public:
  const char* name() const override { return "two-mode"; }
  int num_modes() const override { return 2; }
  int future_steps() const override { return 50; }
  bool predict(const PredictionRequest& request, std::span<payload::AgentPrediction> out,
               std::span<float> scene_probabilities) override {
    if (sleep_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(sleep_ms));
    if (fail) return false;
    for (size_t i = 0; i < request.slots.size(); ++i) {
      const TrackStep* s = request.tracks->newest(request.slots[i]);
      for (int t = 0; t < 50; ++t) {
        const float dt = 0.1f * static_cast<float>(t + 1);
        out[i].modes[0].points[static_cast<size_t>(t)] = {
            s->motion.position.x + s->motion.velocity.x * dt,
            s->motion.position.y + s->motion.velocity.y * dt};
        out[i].modes[1].points[static_cast<size_t>(t)] = {s->motion.position.x,
                                                          s->motion.position.y};
      }
      out[i].modes[0].probability = 0.7f;
      out[i].modes[1].probability = 0.3f;
    }
    scene_probabilities[0] = 0.7f;
    scene_probabilities[1] = 0.3f;
    return true;
  }
  int sleep_ms = 0;
  bool fail = false;
};

RsuCycleConfig config(int capacity = 64) {
  RsuCycleConfig c;
  c.tracks.capacity = capacity;
  c.tracks.history_steps = 20;
  c.encoder.max_agents = capacity;
  c.encoder.rsu_id = 7;
  return c;
}

tracks::TrackFrame crowd(int n, int step) {
  tracks::TrackFrame f;
  f.num_tracks = n;
  for (int i = 0; i < n; ++i) {
    tracks::Track& t = f.tracks[static_cast<size_t>(i)];
    t.id = static_cast<uint32_t>(100 + i);
    t.type = payload::AgentType::kCar;
    t.x = -50.0f + 1.5f * static_cast<float>(step) + static_cast<float>(i);
    t.y = 3.0f * static_cast<float>(i % 7);
    t.v_x = 15.0f;
    t.length = 4.6f;
    t.width = 1.8f;
  }
  return f;
}

struct Received {
  int cycles = 0;
  payload::ReceivedCycle last;
  std::vector<payload::ReceivedAgent> agents;
};

Received receive(std::span<const std::vector<uint8_t>> fragments) {
  Received r;
  payload::PredictionReceiver receiver({}, [&](const payload::ReceivedCycle& c) {
    ++r.cycles;
    r.last = c;
    r.agents.assign(c.agents.begin(), c.agents.end());
  });
  for (const auto& f : fragments) {
    EXPECT_EQ(receiver.accept(f, 0), payload::FragmentStatus::kAccepted);
  }
  receiver.expire(std::numeric_limits<int64_t>::max() / 2);
  return r;
}

TEST(RsuCycle, ModelPredictionsReachTheReceiver) {
  TwoModePredictor model;
  RecordingSink sink;
  RsuCycle cycle(config(), &model, &sink);
  io::SignalSnapshot signals;
  CycleResult result;
  for (int step = 0; step < 5; ++step) {
    sink.clear();
    result = cycle.run(crowd(30, step), signals, 1000u + 100u * static_cast<unsigned>(step));
  }
  EXPECT_TRUE(result.used_model);
  EXPECT_EQ(result.agents, 30);
  ASSERT_GT(sink.fragments().size(), 0u);
  for (const auto& f : sink.fragments()) EXPECT_LE(f.size(), 1200u);
  const Received r = receive(sink.fragments());
  ASSERT_EQ(r.cycles, 1);
  EXPECT_EQ(r.last.rsu_id, 7u);
  EXPECT_EQ(r.last.cycle, 4u);
  EXPECT_EQ(r.last.num_scenes, 2);
  ASSERT_EQ(r.agents.size(), 30u);
  // Straight-ahead mode of agent 100 after 5 s: 75 m further, within the
  // payload's 0.05 m per axis.
  const payload::ReceivedAgent* a = nullptr;
  for (const auto& x : r.agents) a = x.track_id == 100 ? &x : a;
  ASSERT_NE(a, nullptr);
  const payload::ReceivedMode* ahead = payload::mode_in_scene(*a, 0);
  ASSERT_NE(ahead, nullptr);
  EXPECT_NEAR(ahead->points[static_cast<size_t>(ahead->num_points - 1)].x, -50.0f + 6.0f + 75.0f,
              0.06f);
  EXPECT_EQ(cycle.counters().model_cycles, 5u);
}

TEST(RsuCycle, FallsBackToConstantVelocityWhenTheModelFails) {
  TwoModePredictor model;
  model.fail = true;
  RecordingSink sink;
  RsuCycle cycle(config(), &model, &sink);
  io::SignalSnapshot signals;
  cycle.run(crowd(3, 0), signals, 0);
  sink.clear();
  const CycleResult result = cycle.run(crowd(3, 1), signals, 100);
  EXPECT_FALSE(result.used_model);
  EXPECT_STREQ(cycle.last_predictor(), "constant-velocity");
  EXPECT_EQ(cycle.counters().fallback_failed, 2u);
  const Received r = receive(sink.fragments());
  ASSERT_EQ(r.agents.size(), 3u);
  EXPECT_EQ(r.last.num_scenes, 1);
  EXPECT_EQ(r.agents[0].num_modes, 1);
}

TEST(RsuCycle, FallsBackWhenTheModelKeepsMissingTheDeadline) {
  TwoModePredictor model;
  model.sleep_ms = 30;
  RsuCycleConfig c = config();
  c.deadline_ns = 20'000'000;  // 20 ms: every run (30 ms) overruns
  RecordingSink sink;
  RsuCycle cycle(c, &model, &sink);
  io::SignalSnapshot signals;
  // One overrun is a stall; the second in a row a slowdown.
  EXPECT_TRUE(cycle.run(crowd(3, 0), signals, 0).used_model);
  EXPECT_EQ(cycle.run(crowd(3, 1), signals, 0).deadline_event, DeadlineEvent::kSlowdown);
  EXPECT_EQ(cycle.deadline().counters().overruns, 2u);
  for (int step = 2; step < 5; ++step) {
    EXPECT_FALSE(cycle.run(crowd(3, step), signals, 0).used_model);
  }
  EXPECT_EQ(cycle.counters().fallback_deadline, 3u);
  EXPECT_EQ(cycle.deadline().counters().overruns, 2u);
  EXPECT_EQ(cycle.deadline().counters().slowdowns, 1u);
}

// Runs `cycles` cycles of a 30-agent crowd on a manual clock through a slowed
// model; returns which cycles ran the model.
std::vector<bool> run_slowed(RsuCycle& cycle, SlowedPredictor& slowed, int cycles,
                             int agents = 30) {
  io::SignalSnapshot signals;
  std::vector<bool> used;
  for (int i = 0; i < cycles; ++i) {
    slowed.set_cycle(static_cast<uint64_t>(i));
    used.push_back(
        cycle.run(crowd(agents, i), signals, 100u * static_cast<unsigned>(i)).used_model);
  }
  return used;
}

int count_model(const std::vector<bool>& used) {
  return static_cast<int>(std::count(used.begin(), used.end(), true));
}

TEST(RsuCycleStalls, OneStallOf150MsCostsAtMostThreeModelCycles) {
  for (const uint64_t at : {0u, 1u, 7u, 50u, 199u}) {
    ManualClock clock;
    TwoModePredictor model;
    SlowedPredictor slowed(&model, &clock, {stall_at(at, 150)}, 2'000'000);
    RecordingSink sink;
    RsuCycle cycle(config(), &slowed, &sink, &clock);
    const std::vector<bool> used = run_slowed(cycle, slowed, 200);
    EXPECT_GE(count_model(used), 197) << "stall at cycle " << at;
    EXPECT_EQ(slowed.runs_slowed(), 1u);
    EXPECT_EQ(cycle.deadline().counters().slow_runs, 1u);
    EXPECT_EQ(cycle.deadline().counters().slowdowns, 0u);
    EXPECT_EQ(cycle.deadline().counters().overruns, 1u);
  }
}

TEST(RsuCycleStalls, AStallInPayloadSendingIsCountedAndCostsNoModelCycle) {
  // A sink that blocks 150 ms on one cycle's first fragment.
  class StallingSink : public PayloadSink {
   public:
    explicit StallingSink(ManualClock* clock) : clock_(clock) {}
    bool send(std::span<const uint8_t>) override {
      if (++calls_ == 200) clock_->pass(150'000'000);
      return true;
    }

   private:
    ManualClock* clock_;
    int calls_ = 0;
  };
  ManualClock clock;
  TwoModePredictor model;
  SlowedPredictor slowed(&model, &clock, {}, 2'000'000);
  StallingSink sink(&clock);
  RsuCycle cycle(config(), &slowed, &sink, &clock);
  const std::vector<bool> used = run_slowed(cycle, slowed, 200);
  EXPECT_EQ(count_model(used), 200);
  EXPECT_EQ(cycle.deadline().counters().overruns, 1u);
  EXPECT_EQ(cycle.latency(CycleStage::kSend).max_ns, 150'000'000);
}

// First model cycle at or after `from`; -1: none.
int first(const std::vector<bool>& used, bool value, int from) {
  for (size_t i = static_cast<size_t>(from); i < used.size(); ++i) {
    if (used[i] == value) return static_cast<int>(i);
  }
  return -1;
}

TEST(RsuCycleStalls, ASustainedSlowdownFallsBackWithinFiveCyclesAndReturnsWithinFive) {
  ManualClock clock;
  TwoModePredictor model;
  // 40 ms runs of a 100 ms deadline; 3x slower over cycles 50..99.
  SlowedPredictor slowed(&model, &clock, {{50, 99, 3.0, 0}}, 40'000'000);
  RecordingSink sink;
  RsuCycle cycle(config(), &slowed, &sink, &clock);
  const std::vector<bool> used = run_slowed(cycle, slowed, 160);
  EXPECT_EQ(first(used, false, 0), 52) << "two overruns in a row, then the fallback";
  const int back = first(used, true, 100);
  EXPECT_GE(back, 100);
  EXPECT_LE(back, 104);
  EXPECT_EQ(first(used, false, back), -1) << "stays on the model once back";
  const DeadlineCounters& d = cycle.deadline().counters();
  EXPECT_EQ(d.slowdowns, 1u);
  EXPECT_EQ(d.recoveries, 1u);
  EXPECT_GT(d.probes, 5u);
  EXPECT_EQ(cycle.counters().fallback_deadline, static_cast<uint64_t>(160 - count_model(used)));
}

// A model generated at 16 and 64 agents whose time is 1 ms per row.
class SizedPredictor : public TwoModePredictor {
 public:
  explicit SizedPredictor(ManualClock* clock) : clock_(clock) {}
  std::span<const int> sizes() const override { return kSizes; }
  void hold_to_size(int index) override { hold_ = index; }
  int last_size() const override { return last_; }
  bool predict(const PredictionRequest& request, std::span<payload::AgentPrediction> out,
               std::span<float> scene_probabilities) override {
    const int want = static_cast<int>(request.slots.size());
    const int rows = std::min(want, hold_ >= 0 ? kSizes[static_cast<size_t>(hold_)] : kSizes[1]);
    last_ = rows <= kSizes[0] ? 0 : 1;
    rows_ = rows;
    clock_->pass(int64_t{rows} * 1'000'000);
    return TwoModePredictor::predict(request, out, scene_probabilities);
  }
  int rows_ = 0;

 private:
  static constexpr int kSizes[] = {16, 64};
  ManualClock* clock_;
  int hold_ = -1, last_ = -1;
};

TEST(RsuCycleStalls, ASlowdownTooSlowForTheSizeHoldsTheModelSmallerAndLiftsItAfter) {
  ManualClock clock;
  SizedPredictor model(&clock);
  SlowedPredictor slowed(&model, &clock, {{30, 69, 3.0, 0}});
  RecordingSink sink;
  RsuCycle cycle(config(), &slowed, &sink, &clock);
  std::vector<int> rows;
  io::SignalSnapshot signals;
  for (int i = 0; i < 100; ++i) {
    slowed.set_cycle(static_cast<uint64_t>(i));
    // 40 agents: 40 ms unheld, 120 ms slowed; held to 16, 48 ms slowed.
    EXPECT_TRUE(cycle.run(crowd(40, i), signals, 0).used_model) << i;
    rows.push_back(model.rows_);
  }
  EXPECT_EQ(rows[29], 40);
  EXPECT_EQ(rows[32], 16) << "held after two overruns";
  EXPECT_EQ(rows[35], 40) << "a probe of the unheld size (slow: it stays held)";
  EXPECT_EQ(rows[36], 16);
  EXPECT_EQ(rows[70], 16);
  EXPECT_EQ(rows[71], 40) << "the unheld size is back two cycles after the slowdown";
  EXPECT_EQ(rows[99], 40);
  const DeadlineCounters& d = cycle.deadline().counters();
  EXPECT_EQ(d.slowdowns, 1u);
  EXPECT_EQ(d.held_smaller, 30u);  // cycles 32..70 but the probes 35, 39, ..., 67
  EXPECT_EQ(cycle.counters().fallback_deadline, 0u);
}

// issue 18, defect 10: MTUs the profile accepted but the encoder could not
// fill (no agent, or no fragment at all, in most cycles).
TEST(RsuCycle, PayloadSettingsAreCheckedAgainstWhatTheEncoderCanFill) {
  payload::EncoderConfig c;
  std::string error;
  EXPECT_TRUE(check_payload_config(c, &error)) << error;
  c.mtu = 65507;
  EXPECT_FALSE(check_payload_config(c, &error));
  EXPECT_NE(error.find("65000"), std::string::npos) << error;
  for (const size_t mtu : {256u, 300u, 400u}) {
    c.mtu = mtu;
    EXPECT_FALSE(check_payload_config(c, &error)) << mtu;
    const auto at = error.find("needs at least ");
    ASSERT_NE(at, std::string::npos) << error;
    const size_t smallest = std::stoul(error.substr(at + 15));
    EXPECT_GT(smallest, mtu);
    c.mtu = smallest;
    EXPECT_TRUE(check_payload_config(c, &error)) << error;
    c.mtu = smallest - 1;
    EXPECT_FALSE(check_payload_config(c, &error));
  }
}

TEST(RsuCycle, NoModelMeansConstantVelocityEveryCycle) {
  RecordingSink sink;
  RsuCycle cycle(config(), nullptr, &sink);
  io::SignalSnapshot signals;
  for (int step = 0; step < 3; ++step) cycle.run(crowd(5, step), signals, 0);
  EXPECT_EQ(cycle.counters().fallback_no_model, 3u);
  EXPECT_EQ(cycle.counters().agents_predicted, 15u);
}

TEST(RsuCycle, SteadyStateCyclesDoNotAllocate) {
  TwoModePredictor model;
  RecordingSink sink;
  RsuCycleConfig c = config(256);
  RsuCycle cycle(c, &model, &sink);
  io::SignalSnapshot signals;
  std::vector<tracks::TrackFrame> frames;
  for (int step = 0; step < 40; ++step) frames.push_back(crowd(200 + step % 50, step));
  sink.clear();
  cycle.run(frames[0], signals, 0);  // warm-up: first use of every buffer
  uint64_t allocations = 0;
  {
    testing::CountAllocations scope;
    for (int step = 1; step < 40; ++step) {
      sink.clear();
      cycle.run(frames[static_cast<size_t>(step)], signals, 0);
    }
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(cycle.counters().cycles, 40u);
}

}  // namespace
}  // namespace i2x::runtime
