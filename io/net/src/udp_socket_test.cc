#include "i2x/io/udp_socket.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>
#include <vector>

#include "i2x/testing/udp_receive.h"

namespace i2x::io {
namespace {

using i2x::testing::receive_some;

struct Pair {
  UdpSocket rx, tx;
};

Pair loopback_pair() {
  Pair p;
  std::string error;
  EXPECT_TRUE(p.rx.open_receiver("127.0.0.1", 0, &error)) << error;
  EXPECT_NE(p.rx.local_port(), 0);
  EXPECT_TRUE(p.tx.open_sender("127.0.0.1", p.rx.local_port(), &error)) << error;
  return p;
}

TEST(UdpSocket, LoopbackCarriesDatagramsWholeAndInOrder) {
  Pair p = loopback_pair();
  const std::vector<uint8_t> a{1, 2, 3}, b(1200, 7);
  ASSERT_TRUE(p.tx.send(a));
  ASSERT_TRUE(p.tx.send(b));
  const auto got = receive_some(p.rx, 2, 1500);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0], a);
  EXPECT_EQ(got[1], b);
  EXPECT_EQ(p.tx.counters().sent, 2u);
  EXPECT_EQ(p.rx.counters().received, 2u);
}

TEST(UdpSocket, OversizedDatagramsAreDroppedWholeAndTheNextOneStillArrives) {
  Pair p = loopback_pair();
  const std::vector<uint8_t> big(3000, 1), small(100, 2);
  ASSERT_TRUE(p.tx.send(big));
  ASSERT_TRUE(p.tx.send(big));
  ASSERT_TRUE(p.tx.send(small));
  ASSERT_TRUE(p.rx.wait_readable(2000));
  std::vector<uint8_t> buffer(1500);
  size_t n = 0;
  for (int i = 0; i < 40 && n == 0; ++i) {
    p.rx.wait_readable(50);
    n = p.rx.receive(buffer);  // skips both big ones within one call once all are queued
  }
  ASSERT_EQ(n, small.size());
  EXPECT_EQ(std::vector<uint8_t>(buffer.begin(), buffer.begin() + n), small);
  EXPECT_EQ(p.rx.counters().oversized, 2u);
  EXPECT_EQ(p.rx.counters().received, 1u);
  EXPECT_EQ(p.rx.receive(buffer), 0u);
}

TEST(UdpSocket, BadAddressesAreClearErrors) {
  std::string error;
  UdpSocket s;
  EXPECT_FALSE(s.open_sender("not-an-address", 1, &error));
  EXPECT_NE(error.find("not an IPv4 address: not-an-address"), std::string::npos);
  // An address this host does not have cannot be bound.
  EXPECT_FALSE(s.open_receiver("192.0.2.1", 0, &error));
  EXPECT_NE(error.find("bind 192.0.2.1:0"), std::string::npos) << error;
  EXPECT_FALSE(s.is_open());
}

TEST(UdpSocket, AMovedSocketKeepsItsPortAndCounters) {
  Pair p = loopback_pair();
  const uint16_t port = p.rx.local_port();
  ASSERT_TRUE(p.tx.send(std::vector<uint8_t>{9}));
  ASSERT_EQ(receive_some(p.rx, 1, 64).size(), 1u);
  UdpSocket moved = std::move(p.rx);
  EXPECT_FALSE(p.rx.is_open());  // NOLINT(bugprone-use-after-move): the moved-from state is defined
  EXPECT_EQ(moved.local_port(), port);
  EXPECT_EQ(moved.counters().received, 1u);
  ASSERT_TRUE(p.tx.send(std::vector<uint8_t>{8}));
  EXPECT_EQ(receive_some(moved, 1, 64).size(), 1u);
}

// Reads until `want` datagrams arrived or ~2 s passed: loopback delivery is
// asynchronous to send().
std::vector<size_t> read_sizes(UdpSocket& rx, size_t want) {
  std::vector<uint8_t> buffer(1500);
  std::vector<size_t> sizes;
  for (int tries = 0; tries < 200 && sizes.size() < want; ++tries) {
    size_t n = 0;
    const UdpRead r = rx.read(buffer, &n);
    if (r == UdpRead::kDatagram) {
      sizes.push_back(n);
    } else if (r == UdpRead::kNone) {
      rx.wait_readable(10);
    }
  }
  return sizes;
}

TEST(UdpSocket, AnEmptyDatagramIsCountedAndDoesNotHideTheNextOne) {
  Pair p = loopback_pair();
  ASSERT_TRUE(p.tx.send(std::vector<uint8_t>{}));
  ASSERT_TRUE(p.tx.send(std::vector<uint8_t>{}));
  ASSERT_TRUE(p.tx.send(std::vector<uint8_t>{5, 6}));
  // Once all three are queued, one receive() must find the real one.
  ASSERT_TRUE(p.rx.wait_readable(2000));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::vector<uint8_t> buffer(64);
  size_t n = p.rx.receive(buffer);
  EXPECT_EQ(n, 2u);
  EXPECT_EQ(p.rx.counters().empty, 2u);
  // read() reports an empty datagram as one, of size 0, not as "none waiting".
  ASSERT_TRUE(p.tx.send(std::vector<uint8_t>{}));
  EXPECT_EQ(read_sizes(p.rx, 1), std::vector<size_t>{0});
  EXPECT_EQ(p.rx.read(buffer, &n), UdpRead::kNone);
}

TEST(UdpSocket, DatagramsTheKernelDroppedAreCounted) {
  Pair p = loopback_pair();
  if (!p.rx.counts_kernel_drops()) GTEST_SKIP() << "no SO_RXQ_OVFL here (qemu-user lacks it)";
  ASSERT_TRUE(p.rx.set_receive_buffer(4096));  // room for a few datagrams only
  const std::vector<uint8_t> datagram(1000, 3);
  constexpr size_t kSent = 300;
  for (size_t i = 0; i < kSent; ++i) ASSERT_TRUE(p.tx.send(datagram));
  // Let loopback deliver everything before reading (the buffer stays full).
  p.rx.wait_readable(100);
  std::vector<size_t> got = read_sizes(p.rx, 1);
  for (std::vector<size_t> more = read_sizes(p.rx, 1); !more.empty(); more = read_sizes(p.rx, 1)) {
    got.push_back(more[0]);
    if (!p.rx.wait_readable(20)) break;
  }
  ASSERT_LT(got.size(), kSent);  // the buffer did overflow
  // The kernel's count rides on the next datagram queued after the drops.
  ASSERT_TRUE(p.tx.send(datagram));
  ASSERT_EQ(read_sizes(p.rx, 1).size(), 1u);
  EXPECT_EQ(p.rx.counters().received + p.rx.counters().kernel_dropped, kSent + 1);
  EXPECT_GT(p.rx.counters().kernel_dropped, 0u);
}

TEST(DrainTimer, EndsAtMaxReadsOrWhenTheTimeIsUp) {
  const DrainTimer reads({.time_ns = 1'000'000'000, .max_reads = 3});
  EXPECT_FALSE(reads.expired(2));
  EXPECT_TRUE(reads.expired(3));
  const DrainTimer time({.time_ns = -1, .max_reads = 100});
  EXPECT_TRUE(time.expired(0));
}

TEST(UdpSocket, SendingOnAClosedSocketFailsAndCounts) {
  UdpSocket s;
  EXPECT_FALSE(s.send(std::vector<uint8_t>{1}));
  EXPECT_EQ(s.counters().send_failed, 1u);
}

}  // namespace
}  // namespace i2x::io
