#include "i2x/io/serial_protocol.h"

#include <gtest/gtest.h>

#include <vector>

namespace i2x::io {
namespace {

struct Received {
  uint8_t sequence;
  std::vector<uint8_t> payload;
};

class SerialFramerTest : public ::testing::Test {
 protected:
  std::vector<uint8_t> frame(uint8_t sequence, std::vector<uint8_t> payload) {
    std::vector<uint8_t> out(static_cast<size_t>(kSerialMaxFrame));
    const int n = encode_serial_frame(sequence, payload, out);
    out.resize(static_cast<size_t>(n));
    return out;
  }
  void feed(const std::vector<uint8_t>& bytes) {
    framer.feed(bytes, [&](uint8_t seq, std::span<const uint8_t> p) {
      received.push_back({seq, {p.begin(), p.end()}});
    });
  }
  void flush() {
    framer.flush([&](uint8_t seq, std::span<const uint8_t> p) {
      received.push_back({seq, {p.begin(), p.end()}});
    });
  }

  SerialFramer framer;
  std::vector<Received> received;
};

TEST_F(SerialFramerTest, CrcIsCcittFalse) {
  const std::string check = "123456789";
  EXPECT_EQ(serial_crc16({reinterpret_cast<const uint8_t*>(check.data()), check.size()}), 0x29B1);
  // A literal frame: length 2, sequence 7, payload 01 02, CRC over 00 02 07 01 02.
  const std::vector<uint8_t> f = frame(7, {1, 2});
  EXPECT_EQ(f.size(), 8u);
  EXPECT_EQ(f[0], 0xA5);
  EXPECT_EQ(f[1], 0x00);
  EXPECT_EQ(f[2], 0x02);
  EXPECT_EQ(f[3], 0x07);
}

TEST_F(SerialFramerTest, SplitAndMergedReadsGiveEveryFrameOnce) {
  std::vector<uint8_t> a = frame(1, {10, 11, 12});
  std::vector<uint8_t> b = frame(2, {20});
  std::vector<uint8_t> c = frame(3, {});
  for (uint8_t byte : a) feed({byte});  // one byte per read
  std::vector<uint8_t> merged = b;
  merged.insert(merged.end(), c.begin(), c.end());
  feed(merged);  // two frames in one read
  ASSERT_EQ(received.size(), 3u);
  EXPECT_EQ(received[0].payload, (std::vector<uint8_t>{10, 11, 12}));
  EXPECT_EQ(received[1].sequence, 2);
  EXPECT_TRUE(received[2].payload.empty());
  EXPECT_EQ(framer.count(SerialError::kSequenceGap), 0u);
  EXPECT_EQ(framer.pending_bytes(), 0u);
}

TEST_F(SerialFramerTest, GarbageBadCrcAndOversizedCostOnlyThemselves) {
  std::vector<uint8_t> stream = {0x00, 0x13, 0x37};  // line noise
  auto append = [&](const std::vector<uint8_t>& v) {
    stream.insert(stream.end(), v.begin(), v.end());
  };
  append(frame(1, {1}));
  std::vector<uint8_t> corrupt = frame(2, {2, 2});
  corrupt[5] ^= 0xFF;
  append(corrupt);
  append({0xA5, 0x01, 0x01});  // claims 257 bytes
  append(frame(3, {3}));
  append({0xA5});  // a stray start byte: A5 A5 00 reads as length 0xA500
  append(frame(4, {4}));
  feed(stream);
  ASSERT_EQ(received.size(), 3u);
  EXPECT_EQ(received[0].sequence, 1);
  EXPECT_EQ(received[1].sequence, 3);
  EXPECT_EQ(received[2].sequence, 4);
  EXPECT_EQ(framer.count(SerialError::kBadCrc), 1u);
  EXPECT_EQ(framer.count(SerialError::kOversized), 2u);
  EXPECT_EQ(framer.count(SerialError::kSequenceGap), 1u);  // 2 was lost
  EXPECT_GE(framer.count(SerialError::kGarbage), 3u);
}

TEST_F(SerialFramerTest, AFrameCutByAReconnectIsCountedAndTheNextOneKept) {
  std::vector<uint8_t> cut = frame(9, std::vector<uint8_t>(40, 0x55));
  cut.resize(20);
  feed(cut);
  EXPECT_EQ(received.size(), 0u);
  flush();  // the connection dropped
  EXPECT_EQ(framer.count(SerialError::kTruncated), 1u);
  feed(frame(0, {7}));  // a new connection restarts the sequence: no gap
  ASSERT_EQ(received.size(), 1u);
  EXPECT_EQ(framer.count(SerialError::kSequenceGap), 0u);
}

TEST_F(SerialFramerTest, AWholeFrameBehindACutOneSurvivesFlush) {
  std::vector<uint8_t> cut = frame(1, std::vector<uint8_t>(200, 0x11));
  cut.resize(30);  // its length field waits for 206 bytes
  const std::vector<uint8_t> whole = frame(2, {0x22});
  cut.insert(cut.end(), whole.begin(), whole.end());
  feed(cut);
  EXPECT_EQ(received.size(), 0u);  // still plausibly inside frame 1
  flush();
  ASSERT_EQ(received.size(), 1u);
  EXPECT_EQ(received[0].payload, (std::vector<uint8_t>{0x22}));
}

TEST_F(SerialFramerTest, PayloadRecordsDecodeThroughTheDbcLayout) {
  const auto dbc = load_dbc(I2X_SIGNAL_DBC);
  ASSERT_TRUE(dbc.dbc) << dbc.error;
  std::string error;
  const auto codec = SignalCanCodec::create(*dbc.dbc, &error);
  ASSERT_TRUE(codec) << error;
  SignalGroupState g;
  g.group_id = 6;
  g.event_state = EventState::kPermissiveClearance;
  g.likely_end_s = 2.5f;
  std::vector<uint8_t> payload(24);
  codec->encode_record(g, std::span(payload).subspan(0, 8));
  payload[9] = 0x0C;  // record 2: event_state 12 -> rejected
  g.group_id = 7;
  codec->encode_record(g, std::span(payload).subspan(16, 8));
  std::array<SignalGroupState, kMaxSignalGroups> out{};
  EXPECT_EQ(decode_serial_payload(*codec, payload, 5, out, &framer), 2);
  EXPECT_EQ(out[0].group_id, 6);
  EXPECT_EQ(out[0].color, SignalColor::kYellow);
  EXPECT_NEAR(out[0].likely_end_s, 2.5f, 1e-4f);
  EXPECT_EQ(out[1].group_id, 7);
  EXPECT_EQ(framer.count(SerialError::kBadRecord), 1u);
  EXPECT_EQ(decode_serial_payload(*codec, std::span(payload).subspan(0, 12), 5, out, &framer), 0);
  EXPECT_EQ(framer.count(SerialError::kBadPayload), 1u);
}

}  // namespace
}  // namespace i2x::io
