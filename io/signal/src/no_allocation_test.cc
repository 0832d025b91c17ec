// Every signal input's per-cycle work, after start-up, with a counting global
// operator new: the cycle must not touch the heap.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <pty.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "i2x/io/candump.h"
#include "i2x/io/signal_inputs.h"
#include "i2x/io/socketcan_source.h"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace i2x::io {
namespace {

TEST(NoAllocation, EveryInputsCycleWorkStaysOffTheHeap) {
  // ---- start-up: allocation allowed ----
  std::string error;
  auto codec = SignalCanCodec::create(*load_dbc(I2X_SIGNAL_DBC).dbc, &error);
  ASSERT_TRUE(codec) << error;
  SignalTracker tracker;
  SignalGroupState g;
  g.group_id = 3;
  g.event_state = EventState::kStopAndRemain;
  g.likely_end_s = 4.0f;
  const std::vector<SignalGroupState> fd_groups{g, g, g};
  const CanFrame frames[] = {codec->encode_heartbeat({0, 1, 8, 1.0f}), codec->encode_state(g),
                             codec->encode_state_fd(fd_groups), CanFrame{}};
  std::string log;
  for (int i = 0; i < 50; ++i) log += "(1.0) can0 300#0333280028002800\n(1.0) can0 300#bad\n";
  CandumpReplaySource replay(log, ReplayPacing::kAsFastAsPossible);
  CanSignalInput can_input(replay, *codec, tracker);

  int pair[2];
  ASSERT_EQ(socketpair(AF_UNIX, SOCK_DGRAM, 0, pair), 0);
  auto socketcan = SocketCanSource::adopt(pair[0], &error);
  ASSERT_TRUE(socketcan) << error;
  CanSignalInput socket_input(*socketcan, *codec, tracker);
  can_frame kernel_frame{};
  kernel_frame.can_id = 0x300;
  kernel_frame.len = 8;
  kernel_frame.data[0] = 3;
  kernel_frame.data[1] = 0x33;

  int master = -1, slave = -1;
  std::array<char, 128> name{};
  ASSERT_EQ(openpty(&master, &slave, name.data(), nullptr, nullptr), 0);
  SerialSignalInput serial_input(*codec, tracker);
  SerialPortConfig serial_config;
  serial_config.path = name.data();
  ASSERT_TRUE(serial_input.connect(serial_config, &error)) << error;
  std::vector<uint8_t> record(8);
  codec->encode_record(g, record);
  std::vector<uint8_t> serial_frame(static_cast<size_t>(kSerialMaxFrame));
  serial_frame.resize(static_cast<size_t>(encode_serial_frame(1, record, serial_frame)));

  UdpSocket receiver;
  ASSERT_TRUE(receiver.open_receiver("127.0.0.1", 0, &error)) << error;
  const auto mapping = one_to_one_tscbm_mapping(8);
  auto tscbm = TscbmDecoder::create(mapping, &error);
  ASSERT_TRUE(tscbm) << error;
  TscbmSignalInput tscbm_input(receiver, *tscbm, tracker);
  std::vector<uint8_t> blob(kTscbmShortSize, 0);
  blob[0] = kTscbmType;
  blob[1] = kTscbmPhases;
  for (int p = 1; p <= kTscbmPhases; ++p)
    blob[2 + 13 * static_cast<size_t>(p - 1)] = static_cast<uint8_t>(p);
  const int sender = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(receiver.local_port());
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);

  // The producers write before counting starts (their syscalls do not allocate
  // in this process, but keep the measured region to the RSU side alone).
  for (int i = 0; i < 10; ++i) {
    ASSERT_EQ(send(pair[1], &kernel_frame, sizeof kernel_frame, 0),
              static_cast<ssize_t>(sizeof kernel_frame));
    ASSERT_EQ(sendto(sender, blob.data(), blob.size(), 0, reinterpret_cast<const sockaddr*>(&to),
                     sizeof to),
              static_cast<ssize_t>(blob.size()));
    ASSERT_EQ(write(master, serial_frame.data(), serial_frame.size()),
              static_cast<ssize_t>(serial_frame.size()));
  }
  usleep(20000);
  SignalSnapshot snapshot;

  // ---- the cycles: no allocation ----
  const long before = g_allocations.load();
  int groups = 0;
  CanDecodeResult decoded;
  for (int cycle = 0; cycle < 20; ++cycle) {
    const int64_t now = cycle * 100'000'000LL;
    for (const CanFrame& f : frames) codec->decode(f, now, &decoded);
    groups += can_input.poll(now).groups;
    groups += socket_input.poll(now).groups;
    groups += serial_input.poll(now).groups;
    groups += tscbm_input.poll(now).groups;
    tracker.snapshot(now, &snapshot);
  }
  const long allocations = g_allocations.load() - before;
  // The harness itself sees allocations (else a zero above proves nothing).
  const long probe = g_allocations.load();
  auto* heap_int = new int(7);
  const long probed = g_allocations.load() - probe;
  delete heap_int;
  EXPECT_EQ(probed, 1);

  EXPECT_EQ(allocations, 0);
  // The work was real: every source delivered groups.
  EXPECT_EQ(replay.frames(), 50u);
  EXPECT_EQ(replay.count(CandumpError::kBadData), 50u);
  EXPECT_EQ(serial_input.framer().frames(), 10u);
  EXPECT_EQ(tscbm->accepted_messages(), 10u);
  EXPECT_GE(groups, 50 + 10 + 10 + 80);
  close(sender);
  close(pair[1]);
  close(master);
  close(slave);
}

}  // namespace
}  // namespace i2x::io
