#include "i2x/io/socketcan_source.h"

#include <gtest/gtest.h>
#include <linux/can/error.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstring>
#include <thread>

namespace i2x::io {
namespace {

// The kernel side of a CAN_RAW socket delivers one can_frame or canfd_frame per
// datagram; a Unix datagram socketpair carries the same bytes (and SO_TIMESTAMP)
// so everything but socket(PF_CAN) runs here.
class SocketCanSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    int fds[2];
    ASSERT_EQ(socketpair(AF_UNIX, SOCK_DGRAM, 0, fds), 0);
    writer_ = fds[1];
    std::string error;
    auto s = SocketCanSource::adopt(fds[0], &error);
    ASSERT_TRUE(s) << error;
    source.emplace(std::move(*s));
  }
  void TearDown() override { close(writer_); }

  template <typename T>
  void send_struct(const T& frame) {
    ASSERT_EQ(send(writer_, &frame, sizeof frame, 0), static_cast<ssize_t>(sizeof frame));
  }

  int writer_ = -1;
  std::optional<SocketCanSource> source;
};

int64_t wall_clock_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

TEST_F(SocketCanSourceTest, ReadsClassicFdAndErrorFramesWithTimestamps) {
  CanFrame f;
  EXPECT_EQ(source->read(&f), ReadStatus::kNone);  // never blocks
  EXPECT_FALSE(source->wait_readable(0));

  can_frame classic{};
  classic.can_id = 0x300;
  classic.len = 8;
  classic.data[0] = 0x05;
  send_struct(classic);
  canfd_frame fd{};
  fd.can_id = 0x400;
  fd.len = 64;
  fd.flags = CANFD_BRS;
  fd.data[63] = 0x7E;
  send_struct(fd);
  can_frame error{};
  error.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  error.len = CAN_ERR_DLC;
  send_struct(error);
  can_frame extended_remote{};
  extended_remote.can_id = CAN_EFF_FLAG | CAN_RTR_FLAG | 0x1ABCDE;
  send_struct(extended_remote);

  EXPECT_TRUE(source->wait_readable(100));
  const int64_t now = wall_clock_ns();
  ASSERT_EQ(source->read(&f), ReadStatus::kFrame);
  EXPECT_EQ(f.id, 0x300u);
  EXPECT_FALSE(f.fd);
  EXPECT_EQ(f.length, 8);
  EXPECT_EQ(f.data[0], 0x05);
  EXPECT_LT(std::abs(f.timestamp_ns - now), 5'000'000'000);  // from SO_TIMESTAMP, not 0

  ASSERT_EQ(source->read(&f), ReadStatus::kFrame);
  EXPECT_EQ(f.id, 0x400u);
  EXPECT_TRUE(f.fd);
  EXPECT_EQ(f.length, 64);
  EXPECT_EQ(f.data[63], 0x7E);

  ASSERT_EQ(source->read(&f), ReadStatus::kFrame);
  EXPECT_TRUE(f.error);
  EXPECT_EQ(f.id, static_cast<uint32_t>(CAN_ERR_BUSOFF));

  ASSERT_EQ(source->read(&f), ReadStatus::kFrame);
  EXPECT_TRUE(f.extended);
  EXPECT_TRUE(f.remote);
  EXPECT_EQ(f.id, 0x1ABCDEu);
  EXPECT_EQ(source->read(&f), ReadStatus::kNone);
}

TEST_F(SocketCanSourceTest, SkipsMalformedDatagramsWithoutLosingTheNextFrame) {
  const std::array<uint8_t, 5> runt{1, 2, 3, 4, 5};
  ASSERT_EQ(send(writer_, runt.data(), runt.size(), 0), 5);
  std::array<uint8_t, CANFD_MTU + 10> oversized{};
  ASSERT_GT(send(writer_, oversized.data(), oversized.size(), 0), 0);
  can_frame bad_len{};
  bad_len.can_id = 0x300;
  bad_len.len = 9;
  send_struct(bad_len);
  canfd_frame bad_fd_len{};
  bad_fd_len.len = 13;
  send_struct(bad_fd_len);
  can_frame good{};
  good.can_id = 0x2FF;
  good.len = 8;
  send_struct(good);

  CanFrame f;
  ASSERT_EQ(source->read(&f), ReadStatus::kFrame);
  EXPECT_EQ(f.id, 0x2FFu);
  EXPECT_EQ(source->count(SocketCanError::kBadSize), 2u);
  EXPECT_EQ(source->count(SocketCanError::kBadLength), 2u);
}

// Issue 18: a flood beyond what the reader takes made the kernel drop frames,
// and nothing said so. A UDP socket stands in for the CAN socket here: the
// kernel drops datagrams for a full receive buffer and reports the count the
// same way (SO_RXQ_OVFL), through the same recvmsg.
TEST(SocketCanSource, FramesTheKernelDroppedAreCounted) {
  const int rx = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(rx, reinterpret_cast<const sockaddr*>(&addr), sizeof addr), 0);
  socklen_t len = sizeof addr;
  ASSERT_EQ(getsockname(rx, reinterpret_cast<sockaddr*>(&addr), &len), 0);
  const int small = 4096;
  ASSERT_EQ(setsockopt(rx, SOL_SOCKET, SO_RCVBUF, &small, sizeof small), 0);
  std::string error;
  auto source = SocketCanSource::adopt(rx, &error);
  ASSERT_TRUE(source) << error;
  if (!source->counts_kernel_drops()) GTEST_SKIP() << "no SO_RXQ_OVFL here (qemu-user lacks it)";
  const int tx = socket(AF_INET, SOCK_DGRAM, 0);
  can_frame frame{};
  frame.can_id = 0x2FF;
  frame.len = 8;
  constexpr int kSent = 400;
  const auto send_one = [&] {
    ASSERT_EQ(
        sendto(tx, &frame, sizeof frame, 0, reinterpret_cast<const sockaddr*>(&addr), sizeof addr),
        static_cast<ssize_t>(sizeof frame));
  };
  for (int i = 0; i < kSent; ++i) send_one();
  source->wait_readable(100);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  CanFrame f;
  uint64_t read = 0;
  while (source->read(&f) == ReadStatus::kFrame) ++read;
  ASSERT_LT(read, static_cast<uint64_t>(kSent));  // the buffer overflowed
  send_one();  // the drops ride on the next frame queued after them
  ASSERT_TRUE(source->wait_readable(2000));
  ASSERT_EQ(source->read(&f), ReadStatus::kFrame);
  ++read;
  close(tx);
  EXPECT_EQ(read + source->count(SocketCanError::kKernelDropped), kSent + 1u);
  EXPECT_STREQ(to_string(SocketCanError::kKernelDropped), "kernel_dropped");
}

TEST(SocketCanSource, FiltersMatchExactStandardIds) {
  const std::array<uint32_t, 3> ids{767, 768, 1024};
  const auto filters = can_filters_for(ids);
  ASSERT_EQ(filters.size(), 3u);
  EXPECT_EQ(filters[2].can_id, 1024u);
  // The kernel passes a frame when (frame_id & mask) == (filter_id & mask).
  const auto passes = [&](canid_t frame_id) {
    for (const auto& f : filters)
      if ((frame_id & f.can_mask) == (f.can_id & f.can_mask)) return true;
    return false;
  };
  EXPECT_TRUE(passes(768));
  EXPECT_FALSE(passes(769));
  EXPECT_FALSE(passes(768 | CAN_EFF_FLAG));  // an extended 0x300 is another id
  EXPECT_FALSE(passes(768 | CAN_RTR_FLAG));
}

TEST(SocketCanSource, OpenFailsReadablyForAMissingInterface) {
  std::string error;
  SocketCanConfig config;
  config.interface = "i2x-nosuch0";
  EXPECT_FALSE(SocketCanSource::open(config, &error));
  // Without AF_CAN the socket call fails; with it, the interface lookup does.
  EXPECT_TRUE(error.find("PF_CAN") != std::string::npos ||
              error.find("i2x-nosuch0") != std::string::npos)
      << error;
}

}  // namespace
}  // namespace i2x::io
