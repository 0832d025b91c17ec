#include "i2x/payload/udp.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "i2x/payload/capture.h"
#include "i2x/payload/prediction_encoder.h"
#include "i2x/payload/prediction_receiver.h"
#include "test_frames.h"

namespace i2x::payload {
namespace {

// Receives until `want` datagrams arrived or 2 s passed.
std::vector<std::vector<uint8_t>> receive_some(UdpSocket& rx, size_t want, size_t buffer_bytes) {
  std::vector<std::vector<uint8_t>> got;
  std::vector<uint8_t> buffer(buffer_bytes);
  for (int wait = 0; wait < 40 && got.size() < want; ++wait) {
    if (!rx.wait_readable(50)) continue;
    while (const size_t n = rx.receive(buffer))
      got.emplace_back(buffer.begin(), buffer.begin() + n);
  }
  return got;
}

TEST(Udp, LoopbackCarriesACycleFromEncoderToReceiver) {
  std::string error;
  UdpSocket rx;
  ASSERT_TRUE(rx.open_receiver("127.0.0.1", 0, &error)) << error;
  UdpSocket tx;
  ASSERT_TRUE(tx.open_sender("127.0.0.1", rx.local_port(), &error)) << error;

  const auto agents = testing::example_agents(10, 6, 50, 0.1f);
  const io::SignalSnapshot signal = testing::example_signal();
  EncoderConfig config;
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

TEST(Udp, DatagramLargerThanTheBufferIsDroppedAndCounted) {
  std::string error;
  UdpSocket rx;
  ASSERT_TRUE(rx.open_receiver("127.0.0.1", 0, &error)) << error;
  UdpSocket tx;
  ASSERT_TRUE(tx.open_sender("127.0.0.1", rx.local_port(), &error)) << error;
  const std::vector<uint8_t> big(3000, 1);
  const std::vector<uint8_t> small(100, 2);
  ASSERT_TRUE(tx.send(big));
  ASSERT_TRUE(tx.send(small));
  const auto got = receive_some(rx, 1, 1500);
  ASSERT_EQ(got.size(), 1u);  // the small one, whole
  EXPECT_EQ(got[0], small);
  EXPECT_EQ(rx.counters().truncated, 1u);
  EXPECT_EQ(rx.counters().received, 1u);
}

TEST(Udp, BadAddressIsAClearError) {
  std::string error;
  UdpSocket s;
  EXPECT_FALSE(s.open_sender("not-an-address", 1, &error));
  EXPECT_NE(error.find("not an IPv4 address"), std::string::npos);
}

TEST(Udp, ReceiverCaptureRecordsEveryDatagram) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("i2x_udp_capture_" +
                     std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + ".bin");
  std::string error;
  {
    CaptureWriter capture;
    ASSERT_TRUE(capture.open(path.string(), &error)) << error;
    UdpSocket rx;
    ASSERT_TRUE(rx.open_receiver("127.0.0.1", 0, &error)) << error;
    rx.set_capture(&capture);
    UdpSocket tx;
    ASSERT_TRUE(tx.open_sender("127.0.0.1", rx.local_port(), &error)) << error;
    const std::vector<uint8_t> a{1, 2, 3}, b{4, 5};
    ASSERT_TRUE(tx.send(a));
    ASSERT_TRUE(tx.send(b));
    ASSERT_EQ(receive_some(rx, 2, 1500).size(), 2u);
  }
  std::ifstream in(path, std::ios::binary);
  const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), {});
  const std::vector<uint8_t> want{3, 0, 0, 0, 1, 2, 3, 2, 0, 0, 0, 4, 5};
  EXPECT_EQ(bytes, want);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace i2x::payload
