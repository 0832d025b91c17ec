#include "i2x/io/can_log_time_input.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "i2x/io/candump.h"
#include "i2x/io/dbc.h"

namespace i2x::io {
namespace {

const std::string kDbc = I2X_SIGNAL_DBC;
const std::string kLog = std::string(I2X_SOURCE_DIR) + "/tests/hil/socketcan/controller.log";

SignalCanCodec codec() {
  auto parsed = load_dbc(kDbc);
  EXPECT_TRUE(parsed.dbc) << parsed.error;
  std::string error;
  auto c = SignalCanCodec::create(*parsed.dbc, &error);
  EXPECT_TRUE(c) << error;
  return std::move(*c);
}

constexpr int64_t kT0 = 1765600000LL * 1'000'000'000;  // the log's first frame

TEST(CanLogTimeInput, FeedsOnlyFramesUpToTheCycleTime) {
  std::string error;
  auto source = CandumpReplaySource::open(kLog, ReplayPacing::kAsFastAsPossible, &error);
  ASSERT_TRUE(source) << error;
  CanLogTimeInput input(&*source, codec());
  ASSERT_TRUE(input.poll_until(kT0 + 50'000'000));  // the first step: heartbeat + 4 groups
  EXPECT_EQ(input.counters().frames, 5u);
  SignalSnapshot s;
  input.snapshot(kT0 + 50'000'000, &s);
  EXPECT_FALSE(s.controller_stale);
  EXPECT_EQ(s.groups[0].color, SignalColor::kGreen);
  EXPECT_EQ(s.groups[1].color, SignalColor::kRed);
  // Counted down from 30.0 s by the 50 ms since the update.
  EXPECT_NEAR(s.groups[0].likely_end_s, 29.95f, 1e-3f);

  ASSERT_TRUE(input.poll_until(kT0 + 1'050'000'000));
  input.snapshot(kT0 + 1'050'000'000, &s);
  EXPECT_NEAR(s.groups[0].likely_end_s, 29.0f - 0.05f + 0.001f, 2e-3f);  // group 1 sent at +1 ms
  EXPECT_EQ(s.groups[4].group_id, 5);  // from the FD frame at 0.5 s
}

TEST(CanLogTimeInput, SilentControllerGoesStaleAndNeverInventsAColour) {
  std::string error;
  auto source = CandumpReplaySource::open(kLog, ReplayPacing::kAsFastAsPossible, &error);
  ASSERT_TRUE(source) << error;
  CanLogTimeInput input(&*source, codec());
  while (input.poll_until(kT0 + 10'000'000'000LL)) {
  }
  EXPECT_EQ(input.counters().frames, 156u);
  SignalSnapshot s;
  input.snapshot(kT0 + 2'950'000'000LL, &s);  // 50 ms after the last frames
  EXPECT_FALSE(s.controller_stale);
  input.snapshot(kT0 + 3'500'000'000LL, &s);  // 600 ms of silence
  EXPECT_TRUE(s.controller_stale);
  EXPECT_EQ(s.groups[0].color, SignalColor::kUnknown);
  EXPECT_EQ(input.codec().count(CanError::kBadCrc), 1u);
  EXPECT_EQ(input.codec().count(CanError::kUnknownId), 1u);
}

SignalGroupState green(uint8_t id, float likely_s) {
  SignalGroupState g;
  g.group_id = id;
  g.event_state = EventState::kProtectedMovementAllowed;
  g.movement = Movement::kStraight;
  g.likely_end_s = likely_s;
  return g;
}

std::string candump_line(int64_t time_ns, const CanFrame& f) {
  char text[64];
  std::snprintf(text, sizeof text, "(%lld.%06lld) can0 %03X#",
                static_cast<long long>(time_ns / 1'000'000'000),
                static_cast<long long>(time_ns % 1'000'000'000 / 1000), f.id);
  std::string s = text;
  for (int i = 0; i < f.length; ++i) {
    std::snprintf(text, sizeof text, "%02X", f.data[static_cast<size_t>(i)]);
    s += text;
  }
  return s + "\n";
}

constexpr int64_t kStepNs = 100'000'000;

// One state frame of group 1 per 100 ms step; the frame's likely end is its step.
std::vector<std::string> controller_lines(int steps) {
  SignalCanCodec c = codec();
  std::vector<std::string> lines;
  for (int k = 0; k < steps; ++k) {
    lines.push_back(candump_line(kT0 + k * kStepNs, c.encode_state(green(1, 0.01f * k))));
  }
  return lines;
}

std::string joined(const std::vector<std::string>& lines) {
  std::string text;
  for (const std::string& l : lines) text += l;
  return text;
}

struct ReplayRun {
  uint64_t alive_cycles = 0;
  CanFeedCounters counters;
};

// The replay's loop: one poll and one snapshot per 100 ms cycle.
ReplayRun replay(const std::string& log, int cycles) {
  CandumpReplaySource source(log, ReplayPacing::kAsFastAsPossible);
  CanLogTimeInput input(&source, codec());
  ReplayRun run;
  SignalSnapshot s;
  for (int k = 0; k < cycles; ++k) {
    const int64_t t = kT0 + k * kStepNs + 50'000'000;
    input.poll_until(t);
    input.snapshot(t, &s);
    run.alive_cycles += s.controller_stale ? 0 : 1;
  }
  run.counters = input.counters();
  return run;
}

TEST(CanLogTimeInput, AnOrderlyLogKeepsTheControllerAliveEveryCycle) {
  const ReplayRun run = replay(joined(controller_lines(200)), 200);
  EXPECT_EQ(run.alive_cycles, 200u);
  EXPECT_EQ(run.counters.frames, 200u);
  EXPECT_EQ(run.counters.time_backwards + run.counters.time_jumps, 0u);
}

// Issue 18: one far-future line held back every frame after it ("silent" for
// the rest of the replay, drops none).
TEST(CanLogTimeInput, OneFarFutureLineIsSkippedAndCountedNotWaitedFor) {
  std::vector<std::string> lines = controller_lines(200);
  SignalCanCodec c = codec();
  lines.insert(lines.begin() + 50,
               candump_line(kT0 + 1'000'000 * kStepNs, c.encode_state(green(1, 9.0f))));
  const ReplayRun run = replay(joined(lines), 200);
  EXPECT_EQ(run.counters.time_jumps, 1u);
  EXPECT_EQ(run.counters.frames, 200u);
  EXPECT_EQ(run.alive_cycles, 200u);
}

// Issue 18: a reversed log gave 0 frames and "drops none".
TEST(CanLogTimeInput, AReversedLogIsCountedNotSilent) {
  std::vector<std::string> lines = controller_lines(300);
  std::reverse(lines.begin(), lines.end());
  const ReplayRun run = replay(joined(lines), 300);
  const CanFeedCounters& n = run.counters;
  EXPECT_EQ(n.frames + n.time_jumps + n.time_backwards, 300u);  // every line accounted for
  // Lines 101..299 are beyond 10 s of the first cycle, each followed by an
  // earlier one; line 100 is fed when its time comes; 0..99 lie behind it.
  EXPECT_EQ(n.time_jumps, 199u);
  EXPECT_EQ(n.frames, 1u);
  EXPECT_EQ(n.time_backwards, 100u);
}

// Issue 18: 50 lines shifted 10 s back silently lost updates.
TEST(CanLogTimeInput, LinesThatGoBackInTimeAreCountedAndSkipped) {
  std::vector<std::string> lines = controller_lines(200);
  SignalCanCodec c = codec();
  for (int k = 100; k < 150; ++k) {
    lines[static_cast<size_t>(k)] =
        candump_line(kT0 + (k - 100) * kStepNs, c.encode_state(green(1, 0.01f * k)));
  }
  const ReplayRun run = replay(joined(lines), 200);
  EXPECT_EQ(run.counters.time_backwards, 50u);
  EXPECT_EQ(run.counters.frames, 150u);
  EXPECT_EQ(run.counters.time_jumps, 0u);
}

// A controller that really is silent for 30 s, then back: its frames after the
// gap are its own, not a jump to skip.
TEST(CanLogTimeInput, AGenuineGapIsNotAJump) {
  std::vector<std::string> lines = controller_lines(50);
  SignalCanCodec c = codec();
  for (int k = 350; k < 400; ++k) {
    lines.push_back(candump_line(kT0 + k * kStepNs, c.encode_state(green(1, 0.01f * k))));
  }
  const ReplayRun run = replay(joined(lines), 400);
  EXPECT_EQ(run.counters.frames, 100u);
  EXPECT_EQ(run.counters.time_jumps, 0u);
  EXPECT_EQ(run.alive_cycles, 50u + 50u + 2u);  // + the silence timeout's 300 ms
}

// Issue 18: 4,096 frames per poll left a flood beyond the bus rate unread and
// the controller "silent" while its frames waited.
TEST(CanLogTimeInput, AFloodBeyondTheOldPerPollLimitIsReadInOnePoll) {
  SignalCanCodec c = codec();
  std::string log;
  for (int i = 0; i < 20'000; ++i) {
    log += candump_line(kT0 + i * 4'000, c.encode_state(green(1, 0.001f * (i % 1000))));
  }
  CandumpReplaySource source(log, ReplayPacing::kAsFastAsPossible);
  CanLogTimeInput input(&source, codec());
  input.poll_until(kT0 + kStepNs);
  EXPECT_EQ(input.counters().frames, 20'000u);
  EXPECT_EQ(input.counters().polls_over_budget, 0u);
}

}  // namespace
}  // namespace i2x::io
