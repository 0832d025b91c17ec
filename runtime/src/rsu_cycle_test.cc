#include "i2x/runtime/rsu_cycle.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>
#include <vector>

#include "i2x/payload/prediction_receiver.h"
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

TEST(RsuCycle, FallsBackWhenTheModelWouldMissTheDeadline) {
  TwoModePredictor model;
  model.sleep_ms = 30;
  RsuCycleConfig c = config();
  c.deadline_ns = 20'000'000;  // 20 ms: the model's first run (30 ms) shows it cannot make it
  RecordingSink sink;
  RsuCycle cycle(c, &model, &sink);
  io::SignalSnapshot signals;
  EXPECT_TRUE(cycle.run(crowd(3, 0), signals, 0).used_model);
  EXPECT_EQ(cycle.deadline().counters().overruns, 1u);
  for (int step = 1; step < 4; ++step) {
    EXPECT_FALSE(cycle.run(crowd(3, step), signals, 0).used_model);
  }
  EXPECT_EQ(cycle.counters().fallback_deadline, 3u);
  EXPECT_EQ(cycle.deadline().counters().overruns, 1u);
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
