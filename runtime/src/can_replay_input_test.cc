#include "i2x/runtime/can_replay_input.h"

#include <gtest/gtest.h>

#include <string>

#include "i2x/io/candump.h"
#include "i2x/io/dbc.h"

namespace i2x::runtime {
namespace {

const std::string kDbc = std::string(I2X_SOURCE_DIR) + "/io/signal_controller.dbc";
const std::string kLog = std::string(I2X_SOURCE_DIR) + "/tests/hil/socketcan/controller.log";

io::SignalCanCodec codec() {
  auto parsed = io::load_dbc(kDbc);
  EXPECT_TRUE(parsed.dbc) << parsed.error;
  std::string error;
  auto c = io::SignalCanCodec::create(*parsed.dbc, &error);
  EXPECT_TRUE(c) << error;
  return std::move(*c);
}

constexpr int64_t kT0 = 1765600000LL * 1'000'000'000;  // the log's first frame

TEST(CanReplayInput, FeedsOnlyFramesUpToTheCycleTime) {
  std::string error;
  auto source = io::CandumpReplaySource::open(kLog, io::ReplayPacing::kAsFastAsPossible, &error);
  ASSERT_TRUE(source) << error;
  CanReplayInput input(&*source, codec());
  ASSERT_TRUE(input.poll_until(kT0 + 50'000'000));  // the first step: heartbeat + 4 groups
  EXPECT_EQ(input.counters().frames, 5u);
  io::SignalSnapshot s;
  input.snapshot(kT0 + 50'000'000, &s);
  EXPECT_FALSE(s.controller_stale);
  EXPECT_EQ(s.groups[0].color, io::SignalColor::kGreen);
  EXPECT_EQ(s.groups[1].color, io::SignalColor::kRed);
  // Counted down from 30.0 s by the 50 ms since the update.
  EXPECT_NEAR(s.groups[0].likely_end_s, 29.95f, 1e-3f);

  ASSERT_TRUE(input.poll_until(kT0 + 1'050'000'000));
  input.snapshot(kT0 + 1'050'000'000, &s);
  EXPECT_NEAR(s.groups[0].likely_end_s, 29.0f - 0.05f + 0.001f, 2e-3f);  // group 1 sent at +1 ms
  EXPECT_EQ(s.groups[4].group_id, 5);  // from the FD frame at 0.5 s
}

TEST(CanReplayInput, SilentControllerGoesStaleAndNeverInventsAColour) {
  std::string error;
  auto source = io::CandumpReplaySource::open(kLog, io::ReplayPacing::kAsFastAsPossible, &error);
  ASSERT_TRUE(source) << error;
  CanReplayInput input(&*source, codec());
  while (input.poll_until(kT0 + 10'000'000'000LL)) {
  }
  EXPECT_EQ(input.counters().frames, 156u);
  io::SignalSnapshot s;
  input.snapshot(kT0 + 2'950'000'000LL, &s);  // 50 ms after the last frames
  EXPECT_FALSE(s.controller_stale);
  input.snapshot(kT0 + 3'500'000'000LL, &s);  // 600 ms of silence
  EXPECT_TRUE(s.controller_stale);
  EXPECT_EQ(s.groups[0].color, io::SignalColor::kUnknown);
  EXPECT_EQ(input.codec().count(io::CanError::kBadCrc), 1u);
  EXPECT_EQ(input.codec().count(io::CanError::kUnknownId), 1u);
}

}  // namespace
}  // namespace i2x::runtime
