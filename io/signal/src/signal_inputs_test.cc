#include "i2x/io/signal_inputs.h"

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <pty.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <iterator>
#include <thread>
#include <vector>

#include "i2x/io/candump.h"

namespace i2x::io {
namespace {

constexpr int64_t kMs = 1'000'000;

SignalCanCodec make_codec() {
  std::string error;
  auto codec = SignalCanCodec::create(*load_dbc(I2X_SIGNAL_DBC).dbc, &error);
  EXPECT_TRUE(codec) << error;
  return std::move(*codec);
}

SignalGroupState green(uint8_t id, float likely_s) {
  SignalGroupState g;
  g.group_id = id;
  g.event_state = EventState::kProtectedMovementAllowed;
  g.movement = Movement::kStraight;
  g.likely_end_s = likely_s;
  return g;
}

std::string candump_line(const char* time, const CanFrame& f) {
  std::string s = std::string("(") + time + ") can0 ";
  char buffer[8];
  std::snprintf(buffer, sizeof buffer, "%03X#", f.id);
  s += buffer;
  if (f.fd) s += "#0";
  for (int i = 0; i < f.length; ++i) {
    std::snprintf(buffer, sizeof buffer, "%02X", f.data[static_cast<size_t>(i)]);
    s += buffer;
  }
  return s + "\n";
}

TEST(CanSignalInput, ReplayedLogDrivesTheTrackerAndSilenceMakesItStale) {
  SignalCanCodec codec = make_codec();
  std::string log = candump_line("1.000", codec.encode_heartbeat({0, 1, 2, 0.0f}));
  log += candump_line("1.010", codec.encode_state(green(1, 20.0f)));
  log += "(1.020) can0 7FF#00\n";  // not ours
  log += candump_line("1.030", codec.encode_state_fd(std::vector{green(2, 5.0f), green(3, 7.0f)}));
  CandumpReplaySource replay(log, ReplayPacing::kAsFastAsPossible);
  SignalTracker tracker;
  // What the frames do to the tracker, not the 5 ms drain budget: under
  // qemu-arm on a busy host the first poll's four frames can take longer.
  CanSignalInput input(replay, codec, tracker, DrainBudget{.time_ns = 60'000'000'000});
  const PollResult r = input.poll(1000 * kMs);
  EXPECT_EQ(r.items, 4);
  EXPECT_EQ(r.groups, 3);
  EXPECT_EQ(codec.count(CanError::kUnknownId), 1u);
  SignalSnapshot s = tracker.snapshot(1100 * kMs);
  EXPECT_FALSE(s.controller_stale);
  EXPECT_EQ(s.groups[0].color, SignalColor::kGreen);
  EXPECT_NEAR(s.groups[0].likely_end_s, 19.9f, 1e-4f);
  EXPECT_NEAR(s.groups[2].likely_end_s, 6.9f, 1e-4f);
  EXPECT_EQ(input.poll(1300 * kMs).items, 0);  // end of log: nothing new
  s = tracker.snapshot(1301 * kMs);
  EXPECT_TRUE(s.controller_stale);
  EXPECT_EQ(s.groups[0].color, SignalColor::kUnknown);
}

TEST(SerialSignalInput, PtyBytesDriveTheTrackerUntilTheLineHangsUp) {
  int master = -1, slave = -1;
  std::array<char, 128> name{};
  ASSERT_EQ(openpty(&master, &slave, name.data(), nullptr, nullptr), 0);
  SignalCanCodec codec = make_codec();
  SignalTracker tracker;
  SerialSignalInput input(codec, tracker);
  SerialPortConfig config;
  config.path = name.data();
  std::string error;
  ASSERT_TRUE(input.connect(config, &error)) << error;

  std::vector<uint8_t> records(16);
  codec.encode_record(green(4, 3.0f), std::span(records).first(8));
  codec.encode_record(green(5, 9.0f), std::span(records).subspan(8, 8));
  std::vector<uint8_t> frame(static_cast<size_t>(kSerialMaxFrame));
  frame.resize(static_cast<size_t>(encode_serial_frame(1, records, frame)));
  ASSERT_EQ(write(master, frame.data(), frame.size()), static_cast<ssize_t>(frame.size()));
  PollResult r;
  for (int i = 0; i < 50 && r.groups == 0; ++i) {
    usleep(2000);
    r = input.poll(10 * kMs);
  }
  EXPECT_EQ(r.groups, 2);
  EXPECT_EQ(tracker.snapshot(10 * kMs).groups[4].color, SignalColor::kGreen);

  close(master);  // the controller side goes away
  r = input.poll(20 * kMs);
  EXPECT_TRUE(r.failed);
  EXPECT_FALSE(input.connected());
  close(slave);
}

TEST(TscbmSignalInput, UdpBlobDrivesTheTracker) {
  std::ifstream file(std::string(I2X_SHARED_DATA) + "/tscbm/spat_1721238398773.bin",
                     std::ios::binary);
  const std::vector<uint8_t> blob{std::istreambuf_iterator<char>(file),
                                  std::istreambuf_iterator<char>()};
  std::string error;
  UdpSocket receiver;
  ASSERT_TRUE(receiver.open_receiver("127.0.0.1", 0, &error)) << error;
  const auto mapping = one_to_one_tscbm_mapping(8);
  auto decoder = TscbmDecoder::create(mapping, &error);
  ASSERT_TRUE(decoder) << error;
  SignalTracker tracker;
  TscbmSignalInput input(receiver, *decoder, tracker);

  const int sender = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(receiver.local_port());
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(sendto(sender, blob.data(), blob.size(), 0, reinterpret_cast<const sockaddr*>(&to),
                   sizeof to),
            241);
  close(sender);
  PollResult r;
  for (int i = 0; i < 50 && r.items == 0; ++i) {
    receiver.wait_readable(20);
    r = input.poll(5 * kMs);
  }
  EXPECT_EQ(r.groups, 8);
  const SignalSnapshot s = tracker.snapshot(105 * kMs);
  EXPECT_EQ(s.groups[1].color, SignalColor::kGreen);
  EXPECT_EQ(s.groups[0].color, SignalColor::kRed);
  EXPECT_NEAR(s.groups[0].min_end_s, 3.9f, 1e-4f);  // 4.0 s counted down by 100 ms
}

std::vector<uint8_t> real_tscbm() {
  std::ifstream file(std::string(I2X_SHARED_DATA) + "/tscbm/spat_1721238398773.bin",
                     std::ios::binary);
  return {std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>()};
}

void send_to(uint16_t port, const std::vector<uint8_t>& bytes) {
  const int sender = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(port);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(sendto(sender, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to),
                   sizeof to),
            static_cast<ssize_t>(bytes.size()));
  close(sender);
}

// Empty datagrams and a burst beyond what a fixed count would read: one poll
// reads them all, counts the empty ones and keeps the newest blob.
TEST(TscbmSignalInput, OnePollReadsEveryWaitingDatagramAndTheNewestWins) {
  const std::vector<uint8_t> blob = real_tscbm();
  ASSERT_EQ(blob.size(), 241u);
  std::vector<uint8_t> newest = blob;  // phase 2 red instead of green
  newest[210] = newest[211] = 0xFF;    // reds mask: every phase
  newest[214] = newest[215] = 0x00;    // greens mask: none
  std::string error;
  UdpSocket receiver;
  ASSERT_TRUE(receiver.open_receiver("127.0.0.1", 0, &error)) << error;
  auto decoder = TscbmDecoder::create(one_to_one_tscbm_mapping(8), &error);
  ASSERT_TRUE(decoder) << error;
  SignalTracker tracker;
  TscbmSignalInput input(receiver, *decoder, tracker,
                         {.time_ns = 60'000'000'000, .max_reads = 1000});
  send_to(receiver.local_port(), blob);
  for (int i = 0; i < 10; ++i) send_to(receiver.local_port(), {});
  for (int i = 0; i < 30; ++i) send_to(receiver.local_port(), blob);
  send_to(receiver.local_port(), newest);
  ASSERT_TRUE(receiver.wait_readable(2000));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // all 42 queued
  const PollResult r = input.poll(5 * kMs);
  EXPECT_EQ(r.items, 42);
  EXPECT_FALSE(r.over_budget);
  EXPECT_EQ(decoder->count(TscbmError::kWrongLength), 10u);
  EXPECT_EQ(decoder->accepted_messages(), 32u);
  EXPECT_EQ(tracker.snapshot(6 * kMs).groups[1].color, SignalColor::kRed);
}

TEST(TscbmSignalInput, APollThatRunsOutOfBudgetSaysSoAndTheNextGoesOn) {
  const std::vector<uint8_t> blob = real_tscbm();
  std::string error;
  UdpSocket receiver;
  ASSERT_TRUE(receiver.open_receiver("127.0.0.1", 0, &error)) << error;
  auto decoder = TscbmDecoder::create(one_to_one_tscbm_mapping(8), &error);
  ASSERT_TRUE(decoder) << error;
  SignalTracker tracker;
  TscbmSignalInput input(receiver, *decoder, tracker, {.time_ns = 1'000'000'000, .max_reads = 3});
  for (int i = 0; i < 5; ++i) send_to(receiver.local_port(), blob);
  ASSERT_TRUE(receiver.wait_readable(2000));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const PollResult first = input.poll(5 * kMs);
  EXPECT_EQ(first.items, 3);
  EXPECT_TRUE(first.over_budget);
  EXPECT_EQ(input.polls_over_budget(), 1u);
  const PollResult second = input.poll(6 * kMs);
  EXPECT_EQ(second.items, 2);
  EXPECT_FALSE(second.over_budget);
}

TEST(CanSignalInput, OnePollReadsEveryFrameWaitingNotAFixedCount) {
  SignalCanCodec codec = make_codec();
  std::string log;
  for (int i = 0; i < 5000; ++i) {
    char time[32];
    std::snprintf(time, sizeof time, "1.%06d", i);
    log += candump_line(time, codec.encode_state(green(1, static_cast<float>(i % 100))));
  }
  CandumpReplaySource replay(log, ReplayPacing::kAsFastAsPossible);
  SignalTracker tracker;
  // A budget no loaded test machine runs out of: the count is what is tested.
  CanSignalInput input(replay, codec, tracker, {.time_ns = 60'000'000'000, .max_reads = 100'000});
  const PollResult r = input.poll(1000 * kMs);
  EXPECT_EQ(r.items, 5000);
  EXPECT_FALSE(r.over_budget);
  EXPECT_NEAR(tracker.snapshot(1000 * kMs).groups[0].likely_end_s, 99.0f, 1e-4f);  // the last
}

}  // namespace
}  // namespace i2x::io
