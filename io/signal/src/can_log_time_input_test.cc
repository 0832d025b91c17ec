#include "i2x/io/can_log_time_input.h"

#include <gtest/gtest.h>

#include <string>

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

}  // namespace
}  // namespace i2x::io
