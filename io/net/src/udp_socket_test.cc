#include "i2x/io/udp_socket.h"

#include <gtest/gtest.h>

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

TEST(UdpSocket, SendingOnAClosedSocketFailsAndCounts) {
  UdpSocket s;
  EXPECT_FALSE(s.send(std::vector<uint8_t>{1}));
  EXPECT_EQ(s.counters().send_failed, 1u);
}

}  // namespace
}  // namespace i2x::io
