#include "i2x/payload/prediction_encoder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <vector>

#include "i2x/payload/prediction_receiver.h"
#include "prediction_generated.h"
#include "test_frames.h"

namespace i2x::payload {
namespace {

using testing::example_agents;
using testing::example_frame;
using testing::example_signal;

constexpr int kModes = 6;
constexpr int kSteps = 50;
constexpr float kDt = 0.1f;

// These tests pin the Modes coding's bytes and planner cases; the Curve
// coding has its own in curve_coding_test.cc.
EncoderConfig default_config() {
  EncoderConfig c;
  c.coding = PathCoding::kModes;
  c.rsu_id = 42;
  c.cycle_byte_budget = 64 * 1200;
  return c;
}

// Decodes every fragment with a fresh receiver and returns the agents by id.
std::map<uint32_t, ReceivedAgent> decode_all(const PredictionEncoder& encoder,
                                             ReceivedCycle* cycle_out = nullptr) {
  std::map<uint32_t, ReceivedAgent> agents;
  int cycles = 0;
  PredictionReceiver receiver({}, [&](const ReceivedCycle& c) {
    ++cycles;
    for (const ReceivedAgent& a : c.agents) agents[a.track_id] = a;
    if (cycle_out != nullptr) {
      *cycle_out = c;
      cycle_out->agents = {};
    }
  });
  for (int f = 0; f < encoder.fragment_count(); ++f) {
    EXPECT_EQ(receiver.accept(encoder.fragment(f), 0), FragmentStatus::kAccepted);
  }
  EXPECT_EQ(cycles, 1);
  return agents;
}

TEST(PredictionEncoder, RoundTripKeepsEveryFieldWithinResolution) {
  const auto agents = example_agents(3, kModes, kSteps, kDt);
  const io::SignalSnapshot signal = example_signal();
  PredictionEncoder encoder(default_config());
  ASSERT_TRUE(encoder.ok());
  EncodeStats stats;
  ASSERT_EQ(encoder.encode(example_frame(agents, &signal, 7, kModes), &stats), EncodeError::kOk);
  EXPECT_EQ(stats.agents_sent, 3);
  EXPECT_EQ(stats.agents_at_level[0], 3);

  ReceivedCycle cycle;
  const auto got = decode_all(encoder, &cycle);
  EXPECT_TRUE(cycle.complete);
  EXPECT_EQ(cycle.rsu_id, 42u);
  EXPECT_EQ(cycle.cycle, 7u);
  EXPECT_EQ(cycle.horizon_steps, kSteps);
  EXPECT_FLOAT_EQ(cycle.dt_s, kDt);
  ASSERT_EQ(cycle.num_scenes, kModes);
  const PredictionFrame frame = example_frame(agents, &signal, 7, kModes);
  for (int k = 0; k < kModes; ++k) {
    EXPECT_NEAR(cycle.scene_probabilities[static_cast<size_t>(k)],
                frame.scene_probabilities[static_cast<size_t>(k)], 0.5f / 255.0f + 1e-6f);
  }
  for (const io::SignalGroupState& g : signal.groups) {
    const io::SignalGroupState& r = cycle.signal.groups[g.group_id == 0 ? 1 : g.group_id - 1u];
    if (g.group_id == 0) continue;
    EXPECT_EQ(r.group_id, g.group_id);
    EXPECT_EQ(r.event_state, g.event_state);
    EXPECT_EQ(r.color, g.color);
    EXPECT_EQ(r.movement, g.movement);
    EXPECT_NEAR(r.likely_end_s, g.likely_end_s, 0.05f);
    EXPECT_NEAR(r.max_end_s, g.max_end_s, 0.05f);  // -1 (unknown) survives as -1
  }
  EXPECT_FALSE(cycle.signal.controller_stale);
  EXPECT_EQ(cycle.signal.age_ns, 40'000'000);

  ASSERT_EQ(got.size(), 3u);
  const float bound = 0.05f * std::sqrt(2.0f) + 1e-4f;  // half a 0.1 m unit on both axes
  for (const AgentPrediction& a : agents) {
    const ReceivedAgent& r = got.at(a.track_id);
    EXPECT_EQ(r.type, a.type);
    EXPECT_NEAR(r.pose.position.x, a.pose.position.x, 0.005f);
    EXPECT_NEAR(std::remainder(r.pose.heading_rad - a.pose.heading_rad, 6.2831853f), 0.0f, 1e-3f);
    EXPECT_NEAR(r.pose.speed_m_s, a.pose.speed_m_s, 0.005f);
    ASSERT_EQ(r.num_modes, kModes);
    for (int m = 0; m < r.num_modes; ++m) {
      const ReceivedMode& mode = r.modes[static_cast<size_t>(m)];
      EXPECT_EQ(mode.scene, m);  // the example's modes are already most probable first
      ASSERT_EQ(mode.num_points, kSteps);
      for (int t = 0; t < kSteps; ++t) {
        const Point& want = a.modes[static_cast<size_t>(mode.scene)].points[static_cast<size_t>(t)];
        const Point& have = mode.points[static_cast<size_t>(t)];
        EXPECT_LE(std::hypot(have.x - want.x, have.y - want.y), bound) << "t=" << t;
      }
    }
  }
}

TEST(PredictionEncoder, NoAgentsStillSendsTheSignalAndScenes) {
  const io::SignalSnapshot signal = example_signal();
  PredictionEncoder encoder(default_config());
  EncodeStats stats;
  ASSERT_EQ(encoder.encode(example_frame({}, &signal, 2, kModes), &stats), EncodeError::kOk);
  EXPECT_EQ(stats.fragments, 1);
  ReceivedCycle cycle;
  EXPECT_TRUE(decode_all(encoder, &cycle).empty());
  EXPECT_TRUE(cycle.complete);
  EXPECT_EQ(cycle.signal.groups[2].group_id, 3);
}

TEST(PredictionEncoder, FragmentsFitTheMtuAndEachDecodesAlone) {
  const auto agents = example_agents(40, kModes, kSteps, kDt);
  const io::SignalSnapshot signal = example_signal();
  for (const size_t mtu : {size_t{500}, size_t{1200}, size_t{1400}}) {
    EncoderConfig config = default_config();
    config.mtu = mtu;
    config.cycle_byte_budget = 200 * mtu;
    PredictionEncoder encoder(config);
    EncodeStats stats;
    ASSERT_EQ(encoder.encode(example_frame(agents, &signal, 1, kModes), &stats), EncodeError::kOk);
    ASSERT_GT(encoder.fragment_count(), 1);
    std::map<uint32_t, int> seen;
    for (int f = 0; f < encoder.fragment_count(); ++f) {
      EXPECT_LE(encoder.fragment(f).size(), mtu);
      // Alone: a receiver that only ever hears this fragment delivers its agents.
      int delivered = 0;
      PredictionReceiver alone({.max_agents = 64, .assembly_timeout_ns = 1},
                               [&](const ReceivedCycle& c) {
                                 EXPECT_FALSE(c.complete);
                                 EXPECT_EQ(c.num_scenes, kModes);
                                 EXPECT_EQ(c.signal.groups[0].group_id, 1);
                                 for (const ReceivedAgent& a : c.agents) ++seen[a.track_id];
                                 delivered += static_cast<int>(c.agents.size());
                               });
      ASSERT_EQ(alone.accept(encoder.fragment(f), 0), FragmentStatus::kAccepted);
      alone.expire(10);
      EXPECT_GT(delivered, 0);
    }
    EXPECT_EQ(seen.size(), agents.size()) << "mtu " << mtu;
    for (const auto& [id, count] : seen) EXPECT_EQ(count, 1) << id;
    EXPECT_EQ(stats.agents_sent, 40);
  }
}

TEST(PredictionEncoder, BudgetKeepsNearestAgentsInMostDetail) {
  // Agents ordered by distance from the centre: id 1000 nearest.
  const auto agents = example_agents(30, kModes, kSteps, kDt);
  PredictionEncoder encoder([] {
    EncoderConfig c = default_config();
    c.cycle_byte_budget = 6 * 1200;
    return c;
  }());
  EncodeStats stats;
  ASSERT_EQ(encoder.encode(example_frame(agents, nullptr, 3, kModes), &stats), EncodeError::kOk);
  EXPECT_LE(stats.bytes, 6u * 1200u);
  EXPECT_GT(stats.agents_at_level[0], 0);                             // the nearest get all modes
  EXPECT_GT(stats.agents_at_level[3] + stats.agents_at_level[2], 0);  // the far ones thinned

  const auto got = decode_all(encoder);
  // Detail never increases with distance, and what is dropped is the farthest.
  int previous_modes = kModes;
  int previous_points = kSteps;
  bool dropped_before = false;
  for (const AgentPrediction& a : agents) {
    const auto it = got.find(a.track_id);
    if (it == got.end()) {
      dropped_before = true;
      continue;
    }
    EXPECT_FALSE(dropped_before) << "agent " << a.track_id
                                 << " sent after a nearer one was dropped";
    const ReceivedAgent& r = it->second;
    EXPECT_LE(r.num_modes, previous_modes);
    EXPECT_LE(r.modes[0].num_points, previous_points);
    previous_modes = r.num_modes;
    previous_points = r.modes[0].num_points;
  }
  EXPECT_EQ(static_cast<int>(got.size()), stats.agents_sent);
  EXPECT_EQ(stats.agents_sent + stats.agents_dropped, 30);
}

TEST(PredictionEncoder, ThinnedModesKeepTheMostProbable) {
  auto agents = example_agents(1, kModes, kSteps, kDt);
  // Make mode 4 the most probable: it must survive a one-mode detail level.
  agents[0].modes[4].probability = 0.9f;
  EncoderConfig config = default_config();
  config.cycle_byte_budget = 300;  // room for the coarsest level only
  PredictionEncoder encoder(config);
  EncodeStats stats;
  ASSERT_EQ(encoder.encode(example_frame(agents, nullptr, 3, kModes), &stats), EncodeError::kOk);
  ASSERT_EQ(stats.agents_at_level[3], 1);
  const auto got = decode_all(encoder);
  const ReceivedAgent& r = got.at(agents[0].track_id);
  ASSERT_EQ(r.num_modes, 1);
  EXPECT_EQ(r.modes[0].scene, 4);
  EXPECT_EQ(r.modes[0].stride, 5);
  ASSERT_EQ(r.modes[0].num_points, kSteps / 5);
  const Point want = agents[0].modes[4].points[kSteps - 1];
  EXPECT_NEAR(r.modes[0].points[kSteps / 5 - 1].x, want.x, 0.051f);
}

TEST(PredictionEncoder, ConflictZonesDecideTheOrder) {
  const auto agents = example_agents(10, kModes, kSteps, kDt);
  EncoderConfig config = default_config();
  // A zone around the farthest agent: it goes into the first fragment.
  config.conflict_zones[0] = {agents.back().pose.position, 2.0f};
  config.num_conflict_zones = 1;
  PredictionEncoder encoder(config);
  ASSERT_EQ(encoder.encode(example_frame(agents, nullptr, 3, kModes), nullptr), EncodeError::kOk);
  PredictionReceiver receiver({.assembly_timeout_ns = 1}, [&](const ReceivedCycle& c) {
    ASSERT_FALSE(c.agents.empty());
    EXPECT_EQ(c.agents[0].track_id, agents.back().track_id);
  });
  ASSERT_EQ(receiver.accept(encoder.fragment(0), 0), FragmentStatus::kAccepted);
  receiver.expire(10);
  EXPECT_EQ(receiver.counters().cycles_incomplete, 1u);
}

TEST(PredictionEncoder, NonFiniteAgentsAreNotSentAndOthersAre) {
  auto agents = example_agents(4, kModes, kSteps, kDt);
  agents[1].modes[2].points[17].x = std::numeric_limits<float>::quiet_NaN();
  agents[2].pose.heading_rad = std::numeric_limits<float>::infinity();
  PredictionEncoder encoder(default_config());
  EncodeStats stats;
  ASSERT_EQ(encoder.encode(example_frame(agents, nullptr, 3, kModes), &stats), EncodeError::kOk);
  EXPECT_EQ(stats.agents_invalid, 2);
  EXPECT_EQ(stats.agents_sent, 2);
  const auto got = decode_all(encoder);
  EXPECT_TRUE(got.contains(agents[0].track_id));
  EXPECT_TRUE(got.contains(agents[3].track_id));
}

TEST(PredictionEncoder, RuntimeSizesAreBoundedByTheMaxima) {
  EncoderConfig c = default_config();
  c.num_modes = kMaxModes + 1;
  PredictionEncoder too_many_modes(c);
  EXPECT_FALSE(too_many_modes.ok());
  EXPECT_EQ(too_many_modes.encode({}, nullptr), EncodeError::kBadConfig);
  c = default_config();
  c.future_steps = kMaxFutureSteps + 1;
  EXPECT_FALSE(PredictionEncoder(c).ok());
  c = default_config();
  c.max_agents = 2;
  PredictionEncoder small(c);
  const auto agents = example_agents(3, kModes, kSteps, kDt);
  EXPECT_EQ(small.encode(example_frame(agents, nullptr, 0, kModes), nullptr),
            EncodeError::kTooManyAgents);
  // K = 3, T_f = 30 at 0.2 s: a different model, same code.
  c = default_config();
  c.num_modes = 3;
  c.future_steps = 30;
  c.dt_s = 0.2f;
  PredictionEncoder other(c);
  const auto short_agents = example_agents(2, 3, 30, 0.2f);
  ASSERT_EQ(other.encode(example_frame(short_agents, nullptr, 0, 3), nullptr), EncodeError::kOk);
  ReceivedCycle cycle;
  const auto got = decode_all(other, &cycle);
  EXPECT_EQ(cycle.num_scenes, 3);
  EXPECT_EQ(cycle.horizon_steps, 30);
  EXPECT_FLOAT_EQ(cycle.dt_s, 0.2f);
  EXPECT_EQ(got.at(short_agents[0].track_id).modes[0].num_points, 30);
}

}  // namespace
}  // namespace i2x::payload

namespace i2x::payload {
namespace {

TEST(PredictionEncoder, SmoothPathsUseAccelerationCodingJerkyOnesFallBackExactly) {
  auto agents = testing::example_agents(2, kModes, kSteps, kDt);
  // Agent 1, mode 3: a 2 m jump half-way, which no nibble can carry.
  for (int t = 25; t < kSteps; ++t) agents[1].modes[3].points[static_cast<size_t>(t)].x += 2.0f;
  PredictionEncoder encoder(default_config());
  ASSERT_EQ(encoder.encode(testing::example_frame(agents, nullptr, 1, kModes), nullptr),
            EncodeError::kOk);
  int step_coded = 0;
  for (int f = 0; f < encoder.fragment_count(); ++f) {
    for (const fb::Agent* a : *fb::GetPrediction(encoder.fragment(f).data())->agents()) {
      for (const fb::Mode* m : *a->modes()) {
        const bool jerky = a->track_id() == agents[1].track_id && m->scene() == 3;
        EXPECT_EQ(m->coding(), jerky ? fb::DeltaCoding::Step : fb::DeltaCoding::Acceleration);
        EXPECT_EQ(m->deltas()->size(), jerky ? 2u * kSteps : kSteps + 1u);
        step_coded += jerky ? 1 : 0;
      }
    }
  }
  EXPECT_EQ(step_coded, 1);
  // Both codings reconstruct within half a unit per axis.
  PredictionReceiver receiver({.max_agents = 8}, [&](const ReceivedCycle& c) {
    for (const ReceivedAgent& r : c.agents) {
      const AgentPrediction& a = r.track_id == agents[0].track_id ? agents[0] : agents[1];
      for (int m = 0; m < r.num_modes; ++m) {
        const ReceivedMode& mode = r.modes[static_cast<size_t>(m)];
        for (int t = 0; t < mode.num_points; ++t) {
          const Point& want =
              a.modes[static_cast<size_t>(mode.scene)].points[static_cast<size_t>(t)];
          EXPECT_NEAR(mode.points[static_cast<size_t>(t)].x, want.x, 0.0501f);
          EXPECT_NEAR(mode.points[static_cast<size_t>(t)].y, want.y, 0.0501f);
        }
      }
    }
  });
  for (int f = 0; f < encoder.fragment_count(); ++f) {
    EXPECT_EQ(receiver.accept(encoder.fragment(f), 0), FragmentStatus::kAccepted);
  }
  EXPECT_EQ(receiver.counters().cycles_complete, 1u);
}

}  // namespace
}  // namespace i2x::payload

namespace i2x::payload {
namespace {

// Straight at `speed` along +x from (x0, 0), every mode the same.
AgentPrediction straight_agent(uint32_t id, float x0, float speed, float first_jump = 0.0f) {
  AgentPrediction a;
  a.track_id = id;
  a.type = AgentType::kCar;
  a.pose.position = {x0, 0.0f};
  a.pose.speed_m_s = speed;
  for (int k = 0; k < kModes; ++k) {
    a.modes[static_cast<size_t>(k)].probability = 1.0f / kModes;
    for (int t = 0; t < kSteps; ++t) {
      a.modes[static_cast<size_t>(k)].points[static_cast<size_t>(t)] = {
          x0 + first_jump + speed * kDt * static_cast<float>(t + 1), 0.0f};
    }
  }
  return a;
}

TEST(PredictionEncoder, FastAgentsAreNeverThinnedPastWhatAStepCanCarry) {
  // 30 m/s: a stride-5 step is 15 m, more than the 12.7 m a Step byte holds.
  // Under a budget that thins everyone, the fast agent keeps a finer level
  // and every point stays within half a unit per axis.
  std::vector<AgentPrediction> agents;
  for (uint32_t i = 0; i < 40; ++i) agents.push_back(straight_agent(100 + i, 5.0f + i, 8.0f));
  agents.push_back(straight_agent(1, 30.5f, 30.0f));  // among the thinned ones
  EncoderConfig c = default_config();
  c.cycle_byte_budget = 4 * 1200;
  PredictionEncoder encoder(c);
  EncodeStats stats;
  ASSERT_EQ(encoder.encode(example_frame(agents, nullptr, 1, kModes), &stats), EncodeError::kOk);
  ASSERT_GT(stats.agents_at_level[3], 0);  // the budget did thin agents to stride 5
  const auto got = decode_all(encoder);
  const auto fast = got.find(1);
  ASSERT_NE(fast, got.end());
  const ReceivedMode& m = fast->second.modes[0];
  EXPECT_LE(m.stride, 2);
  for (int j = 0; j < m.num_points; ++j) {
    const float t = kDt * static_cast<float>((j + 1) * m.stride);
    EXPECT_NEAR(m.points[static_cast<size_t>(j)].x, 30.5f + 30.0f * t, 0.0501f) << j;
  }
}

TEST(PredictionEncoder, AStepNoCodingCarriesIsCountedInvalidNotSentWrong) {
  std::vector<AgentPrediction> agents = {straight_agent(1, 0.0f, 10.0f),
                                         straight_agent(2, 5.0f, 10.0f, /*first_jump=*/13.0f)};
  PredictionEncoder encoder(default_config());
  EncodeStats stats;
  ASSERT_EQ(encoder.encode(example_frame(agents, nullptr, 1, kModes), &stats), EncodeError::kOk);
  EXPECT_EQ(stats.agents_invalid, 1);
  const auto got = decode_all(encoder);
  EXPECT_EQ(got.count(1), 1u);
  EXPECT_EQ(got.count(2), 0u);
}

}  // namespace
}  // namespace i2x::payload
