#include "i2x/payload/prediction_receiver.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "i2x/payload/prediction_encoder.h"
#include "prediction_generated.h"
#include "test_frames.h"

namespace i2x::payload {
namespace {

using Bytes = std::vector<uint8_t>;
constexpr int kModes = 6;

// Fragments of one encoded cycle, copied out of the encoder.
std::vector<Bytes> encode_cycle(uint32_t cycle, int agents = 12, uint32_t rsu = 9) {
  static const auto kAgents = testing::example_agents(40, kModes, 50, 0.1f);
  static const io::SignalSnapshot kSignal = testing::example_signal();
  EncoderConfig config;
  config.coding = PathCoding::kModes;  // the fragments these tests break or pin
  config.rsu_id = rsu;
  config.cycle_byte_budget = 64 * 1200;
  PredictionEncoder encoder(config);
  const auto frame = testing::example_frame(std::span(kAgents).first(static_cast<size_t>(agents)),
                                            &kSignal, cycle, kModes);
  EXPECT_EQ(encoder.encode(frame, nullptr), EncodeError::kOk);
  std::vector<Bytes> out;
  for (int f = 0; f < encoder.fragment_count(); ++f) {
    const auto s = encoder.fragment(f);
    out.emplace_back(s.begin(), s.end());
  }
  return out;
}

struct Collector {
  std::vector<ReceivedCycle> cycles;
  std::vector<size_t> agent_counts;
  PredictionReceiver::CycleHandler handler() {
    return [this](const ReceivedCycle& c) {
      cycles.push_back(c);
      cycles.back().agents = {};
      agent_counts.push_back(c.agents.size());
    };
  }
};

ReceiverConfig small_config() { return {.max_agents = 64}; }

TEST(PredictionReceiver, ReassemblesFragmentsInAnyOrder) {
  auto fragments = encode_cycle(5);
  ASSERT_GE(fragments.size(), 3u);
  std::mt19937 rng(1);
  std::shuffle(fragments.begin(), fragments.end(), rng);
  Collector got;
  PredictionReceiver receiver(small_config(), got.handler());
  for (const Bytes& f : fragments) EXPECT_EQ(receiver.accept(f, 0), FragmentStatus::kAccepted);
  ASSERT_EQ(got.cycles.size(), 1u);
  EXPECT_TRUE(got.cycles[0].complete);
  EXPECT_EQ(got.cycles[0].cycle, 5u);
  EXPECT_EQ(got.agent_counts[0], 12u);
  EXPECT_EQ(receiver.counters().cycles_complete, 1u);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kAccepted), fragments.size());
}

TEST(PredictionReceiver, JointScenesCollectEveryAgentsModeOfThatScene) {
  const auto agents = testing::example_agents(5, kModes, 50, 0.1f);
  // Agent 2 prefers scene 4: its modes arrive in another order, scenes intact.
  auto reordered = agents;
  reordered[2].modes[4].probability = 0.99f;
  EncoderConfig config;
  config.coding = PathCoding::kModes;  // the fragments these tests break or pin
  config.cycle_byte_budget = 64 * 1200;
  PredictionEncoder encoder(config);
  ASSERT_EQ(encoder.encode(testing::example_frame(reordered, nullptr, 1, kModes), nullptr),
            EncodeError::kOk);
  int checked = 0;
  PredictionReceiver receiver(small_config(), [&](const ReceivedCycle& c) {
    for (int scene = 0; scene < c.num_scenes; ++scene) {
      for (const ReceivedAgent& a : c.agents) {
        const ReceivedMode* mode = mode_in_scene(a, scene);
        ASSERT_NE(mode, nullptr);
        const auto& source = *std::find_if(reordered.begin(), reordered.end(),
                                           [&](const auto& s) { return s.track_id == a.track_id; });
        const Point want = source.modes[static_cast<size_t>(scene)].points[49];
        EXPECT_NEAR(mode->points[49].x, want.x, 0.051f);
        EXPECT_NEAR(mode->points[49].y, want.y, 0.051f);
        ++checked;
      }
    }
    EXPECT_EQ(mode_in_scene(c.agents[0], kModes), nullptr);
  });
  for (int f = 0; f < encoder.fragment_count(); ++f) receiver.accept(encoder.fragment(f), 0);
  EXPECT_EQ(checked, kModes * 5);
}

TEST(PredictionReceiver, DuplicateFragmentIsCountedAndIgnored) {
  const auto fragments = encode_cycle(5);
  Collector got;
  PredictionReceiver receiver(small_config(), got.handler());
  EXPECT_EQ(receiver.accept(fragments[0], 0), FragmentStatus::kAccepted);
  EXPECT_EQ(receiver.accept(fragments[0], 0), FragmentStatus::kDuplicate);
  for (size_t i = 1; i < fragments.size(); ++i) receiver.accept(fragments[i], 0);
  ASSERT_EQ(got.cycles.size(), 1u);
  EXPECT_EQ(got.agent_counts[0], 12u);  // nobody twice
  // After delivery the same fragment is late, not a duplicate.
  EXPECT_EQ(receiver.accept(fragments[1], 0), FragmentStatus::kStale);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kDuplicate), 1u);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kStale), 1u);
}

TEST(PredictionReceiver, FragmentsOfAnOlderCycleAreStale) {
  const auto newer = encode_cycle(8, 1);
  const auto older = encode_cycle(7, 1);
  Collector got;
  PredictionReceiver receiver(small_config(), got.handler());
  EXPECT_EQ(receiver.accept(newer[0], 0), FragmentStatus::kAccepted);
  EXPECT_EQ(receiver.accept(older[0], 0), FragmentStatus::kStale);
  EXPECT_EQ(got.cycles.size(), 1u);
  // The counter wraps: 2 is later than 0xFFFFFFF0.
  const auto other_rsu_old = encode_cycle(0xFFFFFFF0u, 1, 10);
  auto other_rsu_new = encode_cycle(2, 1, 10);
  const uint64_t old_time = fb::GetPrediction(other_rsu_old[0].data())->time_ms();
  ASSERT_TRUE(fb::GetMutablePrediction(other_rsu_new[0].data())->mutate_time_ms(old_time + 1800));
  EXPECT_EQ(receiver.accept(other_rsu_old[0], 0), FragmentStatus::kAccepted);
  EXPECT_EQ(receiver.accept(other_rsu_new[0], 0), FragmentStatus::kAccepted);
  EXPECT_EQ(receiver.accept(other_rsu_old[0], 0), FragmentStatus::kStale);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kStale), 2u);
}

TEST(PredictionReceiver, TruncatedOrCorruptFragmentDoesNotCostTheGoodOnes) {
  const auto fragments = encode_cycle(5);
  Collector got;
  PredictionReceiver receiver(small_config(), got.handler());
  Bytes truncated = fragments[0];
  truncated.resize(truncated.size() / 2);
  EXPECT_EQ(receiver.accept(truncated, 0), FragmentStatus::kVerifyFailed);
  Bytes tiny(fragments[0].begin(), fragments[0].begin() + 5);
  EXPECT_EQ(receiver.accept(tiny, 0), FragmentStatus::kTooShort);
  Bytes wrong_id = fragments[0];
  wrong_id[4] = 'X';
  EXPECT_EQ(receiver.accept(wrong_id, 0), FragmentStatus::kBadIdentifier);
  Bytes garbage(600, 0xA5);
  std::copy_n("I2XP", 4, garbage.begin() + 4);
  EXPECT_EQ(receiver.accept(garbage, 0), FragmentStatus::kVerifyFailed);
  // Every good fragment still makes a complete cycle.
  for (const Bytes& f : fragments) EXPECT_EQ(receiver.accept(f, 0), FragmentStatus::kAccepted);
  ASSERT_EQ(got.cycles.size(), 1u);
  EXPECT_TRUE(got.cycles[0].complete);
  EXPECT_EQ(got.agent_counts[0], 12u);
  const ReceiverCounters& c = receiver.counters();
  EXPECT_EQ(c.of(FragmentStatus::kVerifyFailed), 2u);
  EXPECT_EQ(c.of(FragmentStatus::kTooShort), 1u);
  EXPECT_EQ(c.of(FragmentStatus::kBadIdentifier), 1u);
}

TEST(PredictionReceiver, OversizedFragmentIsRejected) {
  const auto fragments = encode_cycle(5);
  PredictionReceiver receiver({.max_agents = 64, .max_fragment_bytes = 1200}, {});
  Bytes big = fragments[0];
  big.resize(1201, 0);  // FlatBuffers ignores trailing bytes; the size limit does not
  EXPECT_EQ(receiver.accept(big, 0), FragmentStatus::kOversized);
  EXPECT_EQ(receiver.accept(fragments[0], 0), FragmentStatus::kAccepted);
}

TEST(PredictionReceiver, FieldsOutOfRangeAreRejected) {
  const auto fragments = encode_cycle(5);
  PredictionReceiver receiver(small_config(), {});
  const auto mutated = [&](auto&& change) {
    Bytes b = fragments[0];
    change(fb::GetMutablePrediction(b.data()));
    return b;
  };
  const Bytes index_past_count = mutated(
      [](fb::Prediction* p) { ASSERT_TRUE(p->mutate_fragment_index(p->fragment_count())); });
  EXPECT_EQ(receiver.accept(index_past_count, 0), FragmentStatus::kOutOfRange);
  const Bytes zero_stride = mutated([](fb::Prediction* p) {
    ASSERT_TRUE(p->mutable_agents()
                    ->GetMutableObject(0)
                    ->mutable_modes()
                    ->GetMutableObject(0)
                    ->mutate_stride(0));
  });
  EXPECT_EQ(receiver.accept(zero_stride, 0), FragmentStatus::kOutOfRange);
  const Bytes scene_past_count = mutated([](fb::Prediction* p) {
    ASSERT_TRUE(p->mutable_agents()
                    ->GetMutableObject(0)
                    ->mutable_modes()
                    ->GetMutableObject(1)
                    ->mutate_scene(kModes));
  });
  EXPECT_EQ(receiver.accept(scene_past_count, 0), FragmentStatus::kOutOfRange);
  const Bytes too_many_points =
      mutated([](fb::Prediction* p) { ASSERT_TRUE(p->mutate_horizon_steps(10)); });
  EXPECT_EQ(receiver.accept(too_many_points, 0), FragmentStatus::kOutOfRange);
  const Bytes bad_group = mutated([](fb::Prediction* p) {
    auto* g = p->mutable_signal()->mutable_groups()->GetMutableObject(0);
    g->mutate_event_state(12);
  });
  EXPECT_EQ(receiver.accept(bad_group, 0), FragmentStatus::kOutOfRange);
  const Bytes bad_type = mutated([](fb::Prediction* p) {
    ASSERT_TRUE(
        p->mutable_agents()->GetMutableObject(0)->mutate_type(static_cast<fb::AgentType>(77)));
  });
  EXPECT_EQ(receiver.accept(bad_type, 0), FragmentStatus::kOutOfRange);
  // A time whose nanoseconds do not fit int64 (found by the fuzzer).
  const Bytes far_future =
      mutated([](fb::Prediction* p) { ASSERT_TRUE(p->mutate_time_ms(UINT64_MAX)); });
  EXPECT_EQ(receiver.accept(far_future, 0), FragmentStatus::kOutOfRange);
  const Bytes unknown_coding = mutated([](fb::Prediction* p) {
    ASSERT_TRUE(p->mutable_agents()
                    ->GetMutableObject(0)
                    ->mutable_modes()
                    ->GetMutableObject(0)
                    ->mutate_coding(static_cast<fb::DeltaCoding>(9)));
  });
  EXPECT_EQ(receiver.accept(unknown_coding, 0), FragmentStatus::kOutOfRange);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kOutOfRange), 8u);
  EXPECT_EQ(receiver.accept(fragments[0], 0), FragmentStatus::kAccepted);
}

TEST(PredictionReceiver, DuplicateTrackIdsAreRejected) {
  const auto fragments = encode_cycle(5);
  ASSERT_GE(fragments.size(), 2u);
  PredictionReceiver receiver(small_config(), {});
  const uint32_t first_id = fb::GetPrediction(fragments[0].data())->agents()->Get(0)->track_id();
  // Within one fragment.
  Bytes within = fragments[0];
  auto* agents = fb::GetMutablePrediction(within.data())->mutable_agents();
  ASSERT_GE(agents->size(), 1u);
  if (agents->size() >= 2) {
    ASSERT_TRUE(agents->GetMutableObject(1)->mutate_track_id(first_id));
    EXPECT_EQ(receiver.accept(within, 0), FragmentStatus::kDuplicateAgent);
  }
  // Across fragments of one cycle.
  Bytes across = fragments[1];
  ASSERT_TRUE(fb::GetMutablePrediction(across.data())
                  ->mutable_agents()
                  ->GetMutableObject(0)
                  ->mutate_track_id(first_id));
  EXPECT_EQ(receiver.accept(fragments[0], 0), FragmentStatus::kAccepted);
  EXPECT_EQ(receiver.accept(across, 0), FragmentStatus::kDuplicateAgent);
  EXPECT_EQ(receiver.accept(fragments[1], 0), FragmentStatus::kAccepted);
}

TEST(PredictionReceiver, FragmentDisagreeingWithItsCycleIsInconsistent) {
  const auto fragments = encode_cycle(5);
  ASSERT_GE(fragments.size(), 2u);
  PredictionReceiver receiver(small_config(), {});
  EXPECT_EQ(receiver.accept(fragments[0], 0), FragmentStatus::kAccepted);
  Bytes other_count = fragments[1];
  ASSERT_TRUE(fb::GetMutablePrediction(other_count.data())
                  ->mutate_fragment_count(static_cast<uint8_t>(fragments.size() + 1)));
  EXPECT_EQ(receiver.accept(other_count, 0), FragmentStatus::kInconsistent);
  Bytes other_time = fragments[1];
  ASSERT_TRUE(fb::GetMutablePrediction(other_time.data())->mutate_time_ms(1));
  EXPECT_EQ(receiver.accept(other_time, 0), FragmentStatus::kInconsistent);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kInconsistent), 2u);
}

TEST(PredictionReceiver, LostFragmentLosesOnlyItsAgentsAfterTheTimeout) {
  const auto fragments = encode_cycle(5);
  Collector got;
  PredictionReceiver receiver({.max_agents = 64, .assembly_timeout_ns = 300'000'000},
                              got.handler());
  size_t expected_agents = 0;
  for (size_t i = 1; i < fragments.size(); ++i) {
    ASSERT_EQ(receiver.accept(fragments[i], 0), FragmentStatus::kAccepted);
    expected_agents += fb::GetPrediction(fragments[i].data())->agents()->size();
  }
  receiver.expire(200'000'000);
  EXPECT_TRUE(got.cycles.empty());
  receiver.expire(400'000'000);
  ASSERT_EQ(got.cycles.size(), 1u);
  EXPECT_FALSE(got.cycles[0].complete);
  EXPECT_EQ(got.cycles[0].fragments_received & 1u, 0u);
  EXPECT_EQ(got.agent_counts[0], expected_agents);
  EXPECT_EQ(receiver.counters().cycles_incomplete, 1u);
  EXPECT_EQ(receiver.accept(fragments[0], 500'000'000), FragmentStatus::kStale);
}

TEST(PredictionReceiver, NewCyclesEvictTheOldestWhenAllSlotsAreBusy) {
  Collector got;
  PredictionReceiver receiver({.max_agents = 64, .cycles_in_flight = 2}, got.handler());
  for (uint32_t cycle = 1; cycle <= 3; ++cycle) {
    const auto fragments = encode_cycle(cycle);
    ASSERT_EQ(receiver.accept(fragments[0], cycle), FragmentStatus::kAccepted);
  }
  ASSERT_EQ(got.cycles.size(), 1u);  // cycle 1 made room for cycle 3
  EXPECT_EQ(got.cycles[0].cycle, 1u);
  EXPECT_FALSE(got.cycles[0].complete);
}

TEST(PredictionReceiver, TooManySourcesAreCountedUntilOneFallsSilent) {
  PredictionReceiver receiver(small_config(), {});
  for (uint32_t rsu = 0; rsu < PredictionReceiver::kMaxSources; ++rsu) {
    EXPECT_EQ(receiver.accept(encode_cycle(1, 1, rsu)[0], rsu), FragmentStatus::kAccepted);
  }
  EXPECT_EQ(receiver.accept(encode_cycle(1, 1, 100)[0], 1'000'000'000),
            FragmentStatus::kTooManySources);
  // Five seconds later the vehicle has driven on: the RSU heard from longest
  // ago (rsu 0) gives its entry to the new one.
  EXPECT_EQ(receiver.accept(encode_cycle(1, 1, 100)[0], 6'000'000'000), FragmentStatus::kAccepted);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kTooManySources), 1u);
}

TEST(PredictionReceiver, RsuThatRestartsItsCycleCounterIsStillHeard) {
  Collector got;
  PredictionReceiver receiver(small_config(), got.handler());
  auto before = encode_cycle(5000, 1);
  ASSERT_EQ(receiver.accept(before[0], 0), FragmentStatus::kAccepted);
  // After a restart the counter is back at 0 but the time has moved on.
  auto after = encode_cycle(0, 1);
  ASSERT_TRUE(fb::GetMutablePrediction(after[0].data())
                  ->mutate_time_ms(fb::GetPrediction(before[0].data())->time_ms() + 30'000));
  EXPECT_EQ(receiver.accept(after[0], 1), FragmentStatus::kAccepted);
  EXPECT_EQ(receiver.accept(after[0], 2), FragmentStatus::kStale);
  auto next = encode_cycle(1, 1);
  ASSERT_TRUE(fb::GetMutablePrediction(next[0].data())
                  ->mutate_time_ms(fb::GetPrediction(after[0].data())->time_ms() + 100));
  EXPECT_EQ(receiver.accept(next[0], 3), FragmentStatus::kAccepted);
  ASSERT_EQ(got.cycles.size(), 3u);
  EXPECT_EQ(got.cycles[1].cycle, 0u);
  EXPECT_EQ(got.cycles[2].cycle, 1u);
}

// Every fragment of `cycle`, accepted at `now_ns` (100 ms per cycle, as an RSU sends).
void accept_cycle(PredictionReceiver& receiver, uint32_t cycle, int64_t now_ns) {
  for (const Bytes& f : encode_cycle(cycle)) {
    EXPECT_EQ(receiver.accept(f, now_ns), FragmentStatus::kAccepted) << "cycle " << cycle;
  }
}

Bytes forged(uint32_t fragment_of_cycle, int agents) {
  Bytes f = encode_cycle(fragment_of_cycle, agents)[0];
  fb::Prediction* p = fb::GetMutablePrediction(f.data());
  EXPECT_TRUE(p->mutate_cycle(0x40000000u));
  EXPECT_TRUE(p->mutate_time_ms(4'000'000'000'000ull));  // year 2096
  return f;
}

// Issue 18: one forged fragment (cycle 0x40000000, far-future time) made
// every real fragment after it stale for the rest of the capture.
TEST(PredictionReceiver, OneForgedFragmentDoesNotMakeTheRealStreamStale) {
  for (const int forged_agents : {12, 1}) {  // part of a cycle; a whole one-fragment cycle
    SCOPED_TRACE(forged_agents);
    ASSERT_EQ(encode_cycle(1, forged_agents).size() > 1, forged_agents == 12);
    Collector got;
    PredictionReceiver receiver(small_config(), got.handler());
    constexpr int64_t kCycleNs = 100'000'000;
    for (uint32_t c = 1; c <= 3; ++c) accept_cycle(receiver, c, c * kCycleNs);
    EXPECT_EQ(receiver.accept(forged(4, forged_agents), 3 * kCycleNs + 1),
              FragmentStatus::kAccepted);  // it verifies: only what it may move is limited
    for (uint32_t c = 4; c <= 30; ++c) accept_cycle(receiver, c, c * kCycleNs);
    const ReceiverCounters& n = receiver.counters();
    EXPECT_EQ(n.of(FragmentStatus::kStale), 0u);
    EXPECT_EQ(n.cycles_complete, 30u + (forged_agents == 1 ? 1u : 0u));
    EXPECT_EQ(n.cycles_out_of_sequence, forged_agents == 1 ? 1u : 0u);
    EXPECT_EQ(n.newest_reanchored, 0u);
    // Late copies of real cycles are still stale.
    EXPECT_EQ(receiver.accept(encode_cycle(29)[0], 31 * kCycleNs), FragmentStatus::kStale);
  }
}

TEST(PredictionReceiver, AForgedFirstFragmentCostsAtMostOneRealCycle) {
  Collector got;
  PredictionReceiver receiver(small_config(), got.handler());
  constexpr int64_t kCycleNs = 100'000'000;
  EXPECT_EQ(receiver.accept(forged(1, 1), 0), FragmentStatus::kAccepted);
  for (uint32_t c = 1; c <= 10; ++c) accept_cycle(receiver, c, c * kCycleNs);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kStale), 0u);
  EXPECT_EQ(receiver.counters().newest_reanchored, 1u);  // cycle 2 confirmed cycle 1
  // From then on the real stream is the newest: an old real cycle is stale again.
  const Bytes old = encode_cycle(5)[0];
  EXPECT_EQ(receiver.accept(old, 11 * kCycleNs), FragmentStatus::kStale);
}

// Issue 18: fragments of cycle N-1 arriving after the first fragment of cycle
// N were stale though N had not completed.
TEST(PredictionReceiver, ACycleStillOpenBehindANewerOneIsAssembled) {
  Collector got;
  PredictionReceiver receiver(small_config(), got.handler());
  accept_cycle(receiver, 1, 0);
  accept_cycle(receiver, 2, 1);
  const auto three = encode_cycle(3), four = encode_cycle(4);
  ASSERT_GT(four.size(), 1u);
  EXPECT_EQ(receiver.accept(four[0], 2), FragmentStatus::kAccepted);
  for (const Bytes& f : three) EXPECT_EQ(receiver.accept(f, 3), FragmentStatus::kAccepted);
  for (size_t i = 1; i < four.size(); ++i) {
    EXPECT_EQ(receiver.accept(four[i], 4), FragmentStatus::kAccepted);
  }
  ASSERT_EQ(got.cycles.size(), 4u);
  EXPECT_EQ(got.cycles[2].cycle, 3u);
  EXPECT_TRUE(got.cycles[2].complete);
  EXPECT_EQ(got.cycles[3].cycle, 4u);
  EXPECT_TRUE(got.cycles[3].complete);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kStale), 0u);
}

TEST(PredictionReceiver, MoreAgentsThanConfiguredAreRejected) {
  const auto fragments = encode_cycle(5, 12);
  PredictionReceiver receiver({.max_agents = 2}, {});
  int too_many = 0;
  for (const Bytes& f : fragments) {
    too_many += receiver.accept(f, 0) == FragmentStatus::kTooManyAgents ? 1 : 0;
  }
  EXPECT_GT(too_many, 0);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kTooManyAgents),
            static_cast<uint64_t>(too_many));
}

TEST(PredictionReceiver, StatusNamesAreDistinct) {
  for (int a = 0; a < kFragmentStatusCount; ++a) {
    for (int b = a + 1; b < kFragmentStatusCount; ++b) {
      EXPECT_STRNE(fragment_status_name(static_cast<FragmentStatus>(a)),
                   fragment_status_name(static_cast<FragmentStatus>(b)));
    }
  }
}

}  // namespace
}  // namespace i2x::payload
