#include "i2x/io/signal_tracker.h"

#include <gtest/gtest.h>

namespace i2x::io {
namespace {

constexpr int64_t kMs = 1'000'000;

SignalGroupState red_for(uint8_t group, float seconds, int64_t at_ns) {
  SignalGroupState g;
  g.group_id = group;
  g.event_state = EventState::kStopAndRemain;
  g.color = SignalColor::kRed;
  g.movement = Movement::kStraight;
  g.likely_end_s = seconds;
  g.min_end_s = seconds - 1.0f;
  g.max_end_s = -1.0f;
  g.updated_ns = at_ns;
  return g;
}

TEST(SignalTracker, NeverUpdatedIsStaleAndUnknown) {
  SignalTracker t;
  const SignalSnapshot s = t.snapshot(5 * kMs);
  EXPECT_TRUE(s.controller_stale);
  EXPECT_EQ(s.age_ns, -1);
  for (const auto& g : s.groups) {
    EXPECT_EQ(g.group_id, 0);
    EXPECT_EQ(g.color, SignalColor::kUnknown);
  }
}

TEST(SignalTracker, CountsRemainingTimeDownBetweenUpdates) {
  SignalTracker t;
  ASSERT_TRUE(t.update(red_for(2, 10.0f, 1000 * kMs)));
  const SignalSnapshot s = t.snapshot(1250 * kMs);
  EXPECT_FALSE(s.controller_stale);
  EXPECT_EQ(s.age_ns, 250 * kMs);
  const SignalGroupState& g = s.groups[1];
  EXPECT_EQ(g.group_id, 2);
  EXPECT_EQ(g.color, SignalColor::kRed);
  EXPECT_NEAR(g.likely_end_s, 9.75f, 1e-5f);
  EXPECT_NEAR(g.min_end_s, 8.75f, 1e-5f);
  EXPECT_EQ(g.max_end_s, -1.0f);  // unknown stays unknown
  EXPECT_EQ(s.groups[0].group_id, 0);
}

TEST(SignalTracker, SilenceMakesTheControllerStaleAndColoursUnknown) {
  SignalTracker t;  // default 300 ms
  ASSERT_TRUE(t.update(red_for(1, 0.1f, 0)));
  SignalSnapshot s = t.snapshot(300 * kMs);
  EXPECT_FALSE(s.controller_stale);
  EXPECT_EQ(s.groups[0].color, SignalColor::kRed);  // the red has "ended" but stays red:
  EXPECT_EQ(s.groups[0].likely_end_s, 0.0f);        // no colour is invented
  s = t.snapshot(301 * kMs);
  EXPECT_TRUE(s.controller_stale);
  EXPECT_EQ(s.groups[0].group_id, 1);
  EXPECT_EQ(s.groups[0].color, SignalColor::kUnknown);
  EXPECT_EQ(s.groups[0].event_state, EventState::kUnavailable);
  EXPECT_EQ(s.groups[0].likely_end_s, -1.0f);
  EXPECT_EQ(s.groups[0].updated_ns, 0);
}

TEST(SignalTracker, HeartbeatKeepsTheControllerAliveButNotStaleGroups) {
  SignalTracker t({.silence_timeout_ns = 100 * kMs});
  ASSERT_TRUE(t.update(red_for(3, 30.0f, 0)));
  t.heartbeat(180 * kMs);
  const SignalSnapshot s = t.snapshot(200 * kMs);
  EXPECT_FALSE(s.controller_stale);
  EXPECT_EQ(s.age_ns, 20 * kMs);
  EXPECT_EQ(s.groups[2].color, SignalColor::kUnknown);
}

TEST(SignalTracker, RejectsBadGroupIdsAndOlderUpdates) {
  SignalTracker t;
  EXPECT_FALSE(t.update(red_for(0, 1.0f, 0)));
  EXPECT_FALSE(t.update(red_for(33, 1.0f, 0)));
  ASSERT_TRUE(t.update(red_for(4, 5.0f, 100 * kMs)));
  EXPECT_FALSE(t.update(red_for(4, 9.0f, 50 * kMs)));
  EXPECT_NEAR(t.snapshot(100 * kMs).groups[3].likely_end_s, 5.0f, 1e-6f);
}

// Issue 18: a tracks CSV time of 1e10 s became INT64_MIN ns here, and
// now - updated overflowed (UBSan: -9223372036854775808 - 1700018060000000000).
TEST(SignalTracker, TimesAtTheEndsOfInt64DoNotOverflow) {
  SignalTracker t;
  ASSERT_TRUE(t.update(red_for(1, 10.0f, int64_t{1'700'018'060} * 1000 * kMs)));
  const SignalSnapshot past = t.snapshot(INT64_MIN);
  EXPECT_EQ(past.age_ns, 0);  // "before" the update: not aged
  const SignalSnapshot far = t.snapshot(INT64_MAX);
  EXPECT_TRUE(far.controller_stale);
  EXPECT_EQ(far.groups[0].color, SignalColor::kUnknown);
  SignalTracker early;
  ASSERT_TRUE(early.update(red_for(1, 10.0f, INT64_MIN)));
  EXPECT_EQ(early.snapshot(INT64_MAX).age_ns, INT64_MAX);
}

}  // namespace
}  // namespace i2x::io
