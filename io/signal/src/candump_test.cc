#include "i2x/io/candump.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <vector>

namespace i2x::io {
namespace {

TEST(CandumpLine, ParsesClassicFdRemoteAndErrorFrames) {
  CanFrame f;
  CandumpError e{};
  ASSERT_TRUE(parse_candump_line("(1721238398.773000) can0 300#05362C010A00FFFF", &f, &e));
  EXPECT_EQ(f.id, 0x300u);
  EXPECT_FALSE(f.fd || f.extended || f.remote || f.error);
  EXPECT_EQ(f.length, 8);
  EXPECT_EQ(f.data[0], 0x05);
  EXPECT_EQ(f.data[7], 0xFF);
  EXPECT_EQ(f.timestamp_ns, 1721238398773000000);

  ASSERT_TRUE(parse_candump_line("(0.5) vcan0 400##1" + std::string(128, 'A'), &f, &e));
  EXPECT_TRUE(f.fd);
  EXPECT_EQ(f.id, 0x400u);
  EXPECT_EQ(f.length, 64);
  EXPECT_EQ(f.data[63], 0xAA);
  EXPECT_EQ(f.timestamp_ns, 500000000);

  ASSERT_TRUE(parse_candump_line("(1.000001) can1 12345678#DE.AD.BE.EF", &f, &e));
  EXPECT_TRUE(f.extended);
  EXPECT_EQ(f.id, 0x12345678u);
  EXPECT_EQ(f.length, 4);

  ASSERT_TRUE(parse_candump_line("(1.0) can0 2FF#R", &f, &e));
  EXPECT_TRUE(f.remote);
  ASSERT_TRUE(parse_candump_line("(1.0) can0 20000004#0004000000000000", &f, &e));
  EXPECT_TRUE(f.error);
  EXPECT_EQ(f.id, 4u);  // CAN_ERR_CRTL
  ASSERT_TRUE(parse_candump_line("(1.0) can0 123#1122334455667788_C T", &f, &e));
  EXPECT_EQ(f.length, 8);
  ASSERT_TRUE(parse_candump_line("(1.0) can0 123#", &f, &e));
  EXPECT_EQ(f.length, 0);
}

TEST(CandumpLine, NamesTheCauseOfEveryBadLine) {
  const std::vector<std::pair<std::string, CandumpError>> bad{
      {"can0 300#00", CandumpError::kBadTimestamp},
      {"(12.) can0 300#00", CandumpError::kBadTimestamp},
      {"(1.0)can0 300#00", CandumpError::kSyntax},
      {"(1.0) can0 300 00", CandumpError::kBadId},
      {"(1.0) can0 800#00", CandumpError::kBadId},
      {"(1.0) can0 30#00", CandumpError::kBadId},
      {"(1.0) can0 3G0#00", CandumpError::kBadId},
      {"(1.0) can0 E0000000#00", CandumpError::kBadId},
      {"(1.0) can0 300#0", CandumpError::kBadData},
      {"(1.0) can0 300#0X", CandumpError::kBadData},
      {"(1.0) can0 300#000102030405060708", CandumpError::kBadLength},
      {"(1.0) can0 400##1000102030405060708", CandumpError::kBadLength},  // 9 bytes FD
      {"(1.0) can0 400##", CandumpError::kSyntax},
      {"(1.0) can0 300#00 trailing", CandumpError::kSyntax},
  };
  for (const auto& [line, cause] : bad) {
    CanFrame f;
    CandumpError e = CandumpError::kCount;
    EXPECT_FALSE(parse_candump_line(line, &f, &e)) << line;
    EXPECT_EQ(e, cause) << line << " gave " << to_string(e);
  }
}

constexpr const char* kLog =
    "(100.000000) can0 300#0100000000000000\n"
    "garbage line\n"
    "\n"
    "(100.100000) can0 300#02\n"
    "(100.250000) can0 300#0300000000000000\n";

TEST(CandumpReplay, AsFastAsPossibleSkipsAndCountsBadLines) {
  CandumpReplaySource replay(kLog, ReplayPacing::kAsFastAsPossible, [] { return int64_t{0}; });
  std::vector<int> firsts;
  CanFrame f;
  while (replay.read(&f) == ReadStatus::kFrame) firsts.push_back(f.data[0]);
  EXPECT_EQ(firsts,
            (std::vector<int>{1, 2, 3}));  // the 1-byte frame is a frame; the codec judges it
  EXPECT_EQ(replay.count(CandumpError::kBadTimestamp), 1u);
  EXPECT_EQ(replay.frames(), 3u);
  EXPECT_EQ(replay.read(&f), ReadStatus::kEnd);
}

TEST(CandumpReplay, OriginalTimingHoldsFramesUntilDue) {
  int64_t now = 5'000'000'000;
  CandumpReplaySource replay(kLog, ReplayPacing::kOriginalTiming, [&] { return now; });
  CanFrame f;
  ASSERT_EQ(replay.read(&f), ReadStatus::kFrame);  // the first frame starts the clock
  EXPECT_EQ(f.data[0], 1);
  now += 99'000'000;
  EXPECT_EQ(replay.read(&f), ReadStatus::kNone);
  now += 1'000'000;
  ASSERT_EQ(replay.read(&f), ReadStatus::kFrame);
  EXPECT_EQ(f.data[0], 2);
  now += 149'000'000;
  EXPECT_EQ(replay.read(&f), ReadStatus::kNone);
  now += 1'000'000;
  ASSERT_EQ(replay.read(&f), ReadStatus::kFrame);
  EXPECT_EQ(f.data[0], 3);
  EXPECT_EQ(replay.read(&f), ReadStatus::kEnd);
}

TEST(CandumpReplay, OpenReportsAMissingFile) {
  std::string error;
  EXPECT_FALSE(
      CandumpReplaySource::open("/nonexistent/log.txt", ReplayPacing::kAsFastAsPossible, &error));
  EXPECT_NE(error.find("/nonexistent/log.txt"), std::string::npos);
}

}  // namespace
}  // namespace i2x::io
