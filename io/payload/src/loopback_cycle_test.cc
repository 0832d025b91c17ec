// The payload over a real loopback socket: encoder -> UDP -> verifying receiver.
#include <gtest/gtest.h>

#include <vector>

#include "i2x/io/udp_socket.h"
#include "i2x/payload/prediction_encoder.h"
#include "i2x/payload/prediction_receiver.h"
#include "i2x/testing/udp_receive.h"
#include "test_frames.h"

namespace i2x::payload {
namespace {

using io::UdpSocket;

using i2x::testing::receive_some;

TEST(LoopbackCycle, CarriesACycleFromEncoderToReceiver) {
  std::string error;
  UdpSocket rx;
  ASSERT_TRUE(rx.open_receiver("127.0.0.1", 0, &error)) << error;
  UdpSocket tx;
  ASSERT_TRUE(tx.open_sender("127.0.0.1", rx.local_port(), &error)) << error;

  const auto agents = testing::example_agents(10, 6, 50, 0.1f);
  const io::SignalSnapshot signal = testing::example_signal();
  EncoderConfig config;
  config.coding = PathCoding::kModes;  // the fragments these tests break or pin
  config.cycle_byte_budget = 64 * 1200;
  PredictionEncoder encoder(config);
  ASSERT_EQ(encoder.encode(testing::example_frame(agents, &signal, 11, 6), nullptr),
            EncodeError::kOk);
  for (int f = 0; f < encoder.fragment_count(); ++f) EXPECT_TRUE(tx.send(encoder.fragment(f)));

  const auto datagrams = receive_some(rx, static_cast<size_t>(encoder.fragment_count()), 1500);
  ASSERT_EQ(datagrams.size(), static_cast<size_t>(encoder.fragment_count()));
  size_t agents_received = 0;
  PredictionReceiver receiver({.max_agents = 64},
                              [&](const ReceivedCycle& c) { agents_received += c.agents.size(); });
  for (const auto& d : datagrams) EXPECT_EQ(receiver.accept(d, 0), FragmentStatus::kAccepted);
  EXPECT_EQ(agents_received, agents.size());
  EXPECT_EQ(receiver.counters().cycles_complete, 1u);
  EXPECT_EQ(tx.counters().sent, static_cast<uint64_t>(encoder.fragment_count()));
}

}  // namespace
}  // namespace i2x::payload
