#include "i2x/io/signal_can_codec.h"

#include <gtest/gtest.h>

#include <vector>

namespace i2x::io {
namespace {

class SignalCanCodecTest : public ::testing::Test {
 protected:
  void SetUp() override {
    DbcParseResult r = load_dbc(I2X_SIGNAL_DBC);
    ASSERT_TRUE(r.dbc) << r.error;
    std::string error;
    auto c = SignalCanCodec::create(*r.dbc, &error);
    ASSERT_TRUE(c) << error;
    codec.emplace(std::move(*c));
  }

  static CanFrame classic(uint32_t id, std::vector<uint8_t> bytes) {
    CanFrame f;
    f.id = id;
    f.length = static_cast<uint8_t>(bytes.size());
    std::copy(bytes.begin(), bytes.end(), f.data.begin());
    return f;
  }

  static SignalGroupState group(uint8_t id, EventState e, float likely, float min, float max) {
    SignalGroupState g;
    g.group_id = id;
    g.event_state = e;
    g.color = color_of(e);
    g.movement = Movement::kLeft;
    g.likely_end_s = likely;
    g.min_end_s = min;
    g.max_end_s = max;
    return g;
  }

  std::optional<SignalCanCodec> codec;
  CanDecodeResult out;
};

TEST_F(SignalCanCodecTest, DecodesAStateFrameFromLiteralBytes) {
  codec->decode(classic(768, {0x05, 0x36, 0x2C, 0x01, 0x0A, 0x00, 0xFF, 0xFF}), 42, &out);
  ASSERT_EQ(out.group_count, 1);
  EXPECT_EQ(out.rejected, 0);
  const SignalGroupState& g = out.groups[0];
  EXPECT_EQ(g.group_id, 5);
  EXPECT_EQ(g.event_state, EventState::kProtectedMovementAllowed);
  EXPECT_EQ(g.color, SignalColor::kGreen);
  EXPECT_EQ(g.movement, Movement::kRight);
  EXPECT_FLOAT_EQ(g.likely_end_s, 30.0f);
  EXPECT_FLOAT_EQ(g.min_end_s, 1.0f);
  EXPECT_FLOAT_EQ(g.max_end_s, -1.0f);  // 0xFFFF: unknown, not 6553.5 s
  EXPECT_EQ(g.updated_ns, 42);
  EXPECT_EQ(codec->accepted_frames(), 1u);
}

TEST_F(SignalCanCodecTest, EncodedFramesDecodeToTheSameStates) {
  const SignalGroupState a = group(3, EventState::kStopAndRemain, 12.3f, 10.0f, 40.0f);
  codec->decode(codec->encode_state(a), 7, &out);
  ASSERT_EQ(out.group_count, 1);
  EXPECT_EQ(out.groups[0].group_id, 3);
  EXPECT_EQ(out.groups[0].color, SignalColor::kRed);
  EXPECT_NEAR(out.groups[0].likely_end_s, 12.3f, 1e-4f);
  EXPECT_NEAR(out.groups[0].max_end_s, 40.0f, 1e-4f);

  const std::vector<SignalGroupState> fd{
      a, group(9, EventState::kProtectedClearance, 3.0f, -1, -1),
      group(32, EventState::kPermissiveMovementAllowed, 0, 0, 0)};
  const CanFrame f = codec->encode_state_fd(fd);
  EXPECT_TRUE(f.fd);
  EXPECT_EQ(f.length, 64);
  codec->decode(f, 8, &out);
  ASSERT_EQ(out.group_count, 3);  // slots 3..7 are empty (group_id 0)
  EXPECT_EQ(out.rejected, 0);
  EXPECT_EQ(out.groups[1].group_id, 9);
  EXPECT_EQ(out.groups[1].color, SignalColor::kYellow);
  EXPECT_EQ(out.groups[1].min_end_s, -1.0f);
  EXPECT_EQ(out.groups[2].group_id, 32);
}

TEST_F(SignalCanCodecTest, RejectsBadFramesByCauseAndKeepsTheGoodOnes) {
  const CanFrame good = codec->encode_state(group(1, EventState::kStopAndRemain, 5, 5, 5));
  CanFrame fd_on_classic_id = good;
  fd_on_classic_id.fd = true;
  CanFrame remote = good;
  remote.remote = true;
  CanFrame bus_error;
  bus_error.error = true;
  CanFrame extended = good;
  extended.extended = true;

  const std::vector<std::pair<CanFrame, CanError>> bad{
      {classic(0x123, {1, 2, 3}), CanError::kUnknownId},
      {extended, CanError::kUnknownId},
      {classic(768, {0x05, 0x36, 0x2C}), CanError::kWrongLength},
      {fd_on_classic_id, CanError::kWrongFormat},
      {remote, CanError::kRemoteFrame},
      {bus_error, CanError::kErrorFrame},
      {classic(768, {0x05, 0x3A, 0, 0, 0, 0, 0, 0}), CanError::kOutOfRange},  // event_state 10
      {classic(768, {0x00, 0x33, 0, 0, 0, 0, 0, 0}), CanError::kOutOfRange},  // group_id 0
      {classic(768, {0x21, 0x33, 0, 0, 0, 0, 0, 0}), CanError::kOutOfRange},  // group_id 33
      {classic(768, {0x01, 0x73, 0, 0, 0, 0, 0, 0}), CanError::kOutOfRange},  // movement 7
  };
  for (const auto& [frame, cause] : bad) {
    codec->decode(frame, 1, &out);
    EXPECT_EQ(out.group_count, 0);
    EXPECT_EQ(out.rejected, 1);
    EXPECT_EQ(out.first_error, cause) << to_string(cause);
    codec->decode(good, 2, &out);  // the next valid frame is untouched by the bad one
    ASSERT_EQ(out.group_count, 1);
    EXPECT_EQ(out.groups[0].group_id, 1);
  }
  EXPECT_EQ(codec->count(CanError::kUnknownId), 2u);
  EXPECT_EQ(codec->count(CanError::kOutOfRange), 4u);
  EXPECT_EQ(codec->count(CanError::kWrongLength), 1u);
  EXPECT_EQ(codec->count(CanError::kWrongFormat), 1u);
  EXPECT_EQ(codec->count(CanError::kRemoteFrame), 1u);
  EXPECT_EQ(codec->count(CanError::kErrorFrame), 1u);
  EXPECT_EQ(codec->accepted_frames(), bad.size());
  EXPECT_STREQ(to_string(CanError::kBadAliveCounter), "bad_alive_counter");
}

TEST_F(SignalCanCodecTest, ABadFdSlotCostsOnlyThatSlot) {
  const std::vector<SignalGroupState> fd{group(4, EventState::kStopAndRemain, 1, 1, 1),
                                         group(5, EventState::kStopAndRemain, 2, 2, 2),
                                         group(6, EventState::kStopAndRemain, 3, 3, 3)};
  CanFrame f = codec->encode_state_fd(fd);
  f.data[9] = 0x0F;  // slot 1: event_state 15
  codec->decode(f, 1, &out);
  ASSERT_EQ(out.group_count, 2);
  EXPECT_EQ(out.groups[0].group_id, 4);
  EXPECT_EQ(out.groups[1].group_id, 6);
  EXPECT_EQ(out.rejected, 1);
  EXPECT_EQ(codec->count(CanError::kOutOfRange), 1u);
}

TEST_F(SignalCanCodecTest, HeartbeatChecksCrcAndAliveCounter) {
  ControllerHeartbeat hb{254, 1, 8, 42.5f};
  CanFrame f = codec->encode_heartbeat(hb);
  codec->decode(f, 1, &out);
  ASSERT_TRUE(out.has_heartbeat);
  EXPECT_EQ(out.heartbeat.alive_counter, 254);
  EXPECT_EQ(out.heartbeat.controller_mode, 1);
  EXPECT_EQ(out.heartbeat.num_groups, 8);
  EXPECT_NEAR(out.heartbeat.cycle_time_s, 42.5f, 1e-4f);

  codec->decode(f, 2, &out);  // same counter again: the sender is frozen
  EXPECT_FALSE(out.has_heartbeat);
  EXPECT_EQ(out.first_error, CanError::kBadAliveCounter);

  hb.alive_counter = 255;
  f = codec->encode_heartbeat(hb);
  f.data[7] ^= 0x01;
  codec->decode(f, 3, &out);
  EXPECT_EQ(out.first_error, CanError::kBadCrc);
  f.data[7] ^= 0x01;
  codec->decode(f, 4, &out);
  EXPECT_TRUE(out.has_heartbeat);

  hb.alive_counter = 0;  // wraps
  codec->decode(codec->encode_heartbeat(hb), 5, &out);
  EXPECT_TRUE(out.has_heartbeat);
  hb.alive_counter = 5;  // skipped 1..4: rejected, then resynchronised
  codec->decode(codec->encode_heartbeat(hb), 6, &out);
  EXPECT_EQ(out.first_error, CanError::kBadAliveCounter);
  hb.alive_counter = 6;
  codec->decode(codec->encode_heartbeat(hb), 7, &out);
  EXPECT_TRUE(out.has_heartbeat);

  hb.alive_counter = 7;
  hb.controller_mode = 5;  // VAL_ ends at 4 (preempt); the DBC's range says [0|4]
  codec->decode(codec->encode_heartbeat(hb), 8, &out);
  EXPECT_EQ(out.first_error, CanError::kOutOfRange);

  EXPECT_EQ(codec->count(CanError::kBadCrc), 1u);
  EXPECT_EQ(codec->count(CanError::kBadAliveCounter), 2u);
}

TEST_F(SignalCanCodecTest, HeartbeatCrcIsSaeJ1850OverBytesZeroToSix) {
  // CRCs from a bit-by-bit reference (poly 0x1D, init 0xFF, xorout 0xFF), not
  // from the codec: counter 42, mode normal, 8 groups, cycle 42.5 s.
  codec->decode(classic(767, {0x2A, 0x01, 0x08, 0xA9, 0x01, 0x00, 0x00, 0xCD}), 1, &out);
  ASSERT_TRUE(out.has_heartbeat) << to_string(out.first_error);
  EXPECT_NEAR(out.heartbeat.cycle_time_s, 42.5f, 1e-4f);
  const CanFrame encoded = codec->encode_heartbeat({1, 1, 8, 0.0f});
  EXPECT_EQ(encoded.data[7], 0x66);
  for (size_t i = 0; i < 7; ++i) {  // every covered byte is covered
    CanFrame f = classic(767, {0x2B, 0x01, 0x08, 0xA9, 0x01, 0x00, 0x00, 0xCD});
    f.data[0] = 0x2B;
    f.data[i] ^= 0x10;
    codec->decode(f, 2, &out);
    EXPECT_EQ(out.first_error, CanError::kBadCrc) << "byte " << i;
  }
}

}  // namespace
}  // namespace i2x::io
