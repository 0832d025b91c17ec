#include "i2x/io/dbc.h"

#include <gtest/gtest.h>

#include <array>

namespace i2x::io {
namespace {

TEST(Dbc, ParsesTheControllerDbc) {
  DbcParseResult r = load_dbc(I2X_SIGNAL_DBC);
  ASSERT_TRUE(r.dbc) << r.error;
  const Dbc& dbc = *r.dbc;
  ASSERT_EQ(dbc.messages.size(), 3u);
  const DbcMessage* hb = dbc.find_message("CTRL_HEARTBEAT");
  const DbcMessage* st = dbc.find_message("SG_STATE");
  const DbcMessage* fd = dbc.find_message("SG_STATE_FD");
  ASSERT_TRUE(hb && st && fd);
  EXPECT_EQ(hb->id, 767u);
  EXPECT_EQ(st->id, 768u);
  EXPECT_EQ(fd->id, 1024u);
  EXPECT_FALSE(st->fd);
  EXPECT_TRUE(fd->fd);
  EXPECT_EQ(fd->length, 64);
  EXPECT_EQ(fd->signals.size(), 48u);
  const DbcSignal* likely = st->find_signal("likely_end");
  ASSERT_NE(likely, nullptr);
  EXPECT_EQ(likely->start_bit, 16);
  EXPECT_EQ(likely->length, 16);
  EXPECT_TRUE(likely->little_endian);
  EXPECT_DOUBLE_EQ(likely->factor, 0.1);
  EXPECT_EQ(likely->raw_min, 0);
  EXPECT_EQ(likely->raw_max, 65534);  // 6553.4 s; 0xFFFF is "unknown"
  EXPECT_EQ(st->find_signal("group_id")->raw_min, 1);
}

TEST(Dbc, DecodesIntelSignalsFromLiteralBytes) {
  const Dbc dbc = *load_dbc(I2X_SIGNAL_DBC).dbc;
  const DbcMessage& st = *dbc.find_message("SG_STATE");
  // group 5, event_state 6 (low nibble), movement 3 (high nibble), likely 30.0 s
  const std::array<uint8_t, 8> frame{0x05, 0x36, 0x2C, 0x01, 0x00, 0x00, 0xFF, 0xFF};
  EXPECT_EQ(dbc_raw(*st.find_signal("group_id"), frame), 5);
  EXPECT_EQ(dbc_raw(*st.find_signal("event_state"), frame), 6);
  EXPECT_EQ(dbc_raw(*st.find_signal("movement"), frame), 3);
  const DbcSignal& likely = *st.find_signal("likely_end");
  EXPECT_NEAR(dbc_physical(likely, dbc_raw(likely, frame)), 30.0, 1e-9);
  EXPECT_EQ(dbc_raw(*st.find_signal("max_end"), frame), 0xFFFF);
  EXPECT_FALSE(dbc_in_range(*st.find_signal("max_end"), 0xFFFF));
}

TEST(Dbc, DecodesMotorolaAndSignedSignals) {
  const char* text =
      "BO_ 100 M: 4 X\n"
      " SG_ big : 7|16@0+ (1,0) [0|0] \"\" Y\n"
      " SG_ nibbles : 19|12@0+ (1,0) [0|0] \"\" Y\n"
      " SG_ neg : 24|8@1- (0.5,-1) [-20|20] \"\" Y\n";
  DbcParseResult r = parse_dbc(text);
  ASSERT_TRUE(r.dbc) << r.error;
  const DbcMessage& m = r.dbc->messages[0];
  const std::array<uint8_t, 4> frame{0x12, 0x34, 0x0A, 0xFE};
  EXPECT_EQ(dbc_raw(*m.find_signal("big"), frame), 0x1234);
  EXPECT_EQ(dbc_raw(*m.find_signal("nibbles"), std::array<uint8_t, 4>{0, 0, 0x0A, 0xBC}), 0xABC);
  const DbcSignal& neg = *m.find_signal("neg");
  EXPECT_EQ(dbc_raw(neg, frame), -2);
  EXPECT_DOUBLE_EQ(dbc_physical(neg, -2), -2.0);
  EXPECT_EQ(neg.raw_min, -38);
  EXPECT_EQ(neg.raw_max, 42);
  EXPECT_FALSE(m.find_signal("big")->has_range);
}

TEST(Dbc, PutRawIsTheInverseOfRaw) {
  const char* text =
      "BO_ 100 M: 8 X\n"
      " SG_ a : 3|12@0+ (1,0) [0|0] \"\" Y\n"
      " SG_ b : 21|13@1- (1,0) [0|0] \"\" Y\n"
      " SG_ c : 63|1@1+ (1,0) [0|0] \"\" Y\n";
  const Dbc dbc = *parse_dbc(text).dbc;
  const DbcMessage& m = dbc.messages[0];
  std::array<uint8_t, 8> frame{};
  frame.fill(0x5A);  // neighbours of each signal must survive the write
  dbc_put_raw(*m.find_signal("a"), 0xABC, frame);
  dbc_put_raw(*m.find_signal("b"), -1234, frame);
  dbc_put_raw(*m.find_signal("c"), 1, frame);
  EXPECT_EQ(dbc_raw(*m.find_signal("a"), frame), 0xABC);
  EXPECT_EQ(dbc_raw(*m.find_signal("b"), frame), -1234);
  EXPECT_EQ(dbc_raw(*m.find_signal("c"), frame), 1);
  EXPECT_EQ(frame[0] & 0xF0, 0x50);  // bits 7..4 of byte 0 lie outside signal a
  EXPECT_EQ(frame[5], 0x5A);         // between b (bits 21..33) and c (bit 63)
}

TEST(Dbc, RejectsWhatItCannotDecodeWithALineNumber) {
  EXPECT_NE(parse_dbc("BO_ 1 M: 8 X\n SG_ s M : 0|8@1+ (1,0) [0|0] \"\" Y\n")
                .error.find("line 2: multiplexed"),
            std::string::npos);
  EXPECT_NE(parse_dbc("BO_ 1 M: 2 X\n SG_ s : 12|8@1+ (1,0) [0|0] \"\" Y\n").error.find("outside"),
            std::string::npos);
  EXPECT_NE(parse_dbc("BO_ 1 M: 8 X\n SG_ s : 0|8@1+ (1,0) [0|0 \"\" Y\n").error.find("SG_"),
            std::string::npos);
  EXPECT_FALSE(parse_dbc("BO_ 99999999999999999999 M: 8 X\n").dbc);
  EXPECT_FALSE(parse_dbc("BO_ 1 A: 8 X\nBO_ 1 B: 8 X\n").dbc);
  EXPECT_NE(load_dbc("/nonexistent/x.dbc").error.find("cannot open"), std::string::npos);
}

}  // namespace
}  // namespace i2x::io
