#include "i2x/io/tscbm.h"

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <fstream>
#include <iterator>
#include <vector>

#include "i2x/io/udp_socket.h"

namespace i2x::io {
namespace {

std::vector<uint8_t> real_blob() {
  std::ifstream file(std::string(I2X_SHARED_DATA) + "/tscbm/spat_1721238398773.bin",
                     std::ios::binary);
  return {std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>()};
}

// Writes a message at the README's offsets, independently of the parser.
class CraftedTscbm {
 public:
  explicit CraftedTscbm(size_t size) : bytes(size, 0) {
    bytes[0] = 0xCD;
    bytes[1] = 16;
    for (int p = 1; p <= 16; ++p) bytes[block(p)] = static_cast<uint8_t>(p);
  }
  static size_t block(int phase) { return 2 + 13 * static_cast<size_t>(phase - 1); }
  void put16(size_t at, uint16_t v) {
    bytes[at] = static_cast<uint8_t>(v >> 8);
    bytes[at + 1] = static_cast<uint8_t>(v);
  }
  // field 0 vehicle min .. 5 overlap max
  void time(int phase, int field, uint16_t tenths) {
    put16(block(phase) + 1 + 2 * static_cast<size_t>(field), tenths);
  }
  // mask 0 reds, 1 yellows, 2 greens, 3 don't walks, 4 ped clears, 5 walks,
  // 6..8 overlap reds/yellows/greens, 9 flashing phases, 10 flashing overlaps
  void mask(int index, uint16_t v) { put16(210 + 2 * static_cast<size_t>(index), v); }
  std::vector<uint8_t> bytes;
};

std::optional<TscbmDecoder> decoder_for(const std::vector<TscbmMapping>& mapping) {
  std::string error;
  auto d = TscbmDecoder::create(mapping, &error);
  EXPECT_TRUE(d) << error;
  return d;
}

TEST(Tscbm, RealBlobDecodesToAConsistentPicture) {
  const std::vector<uint8_t> blob = real_blob();
  ASSERT_EQ(blob.size(), 241u);
  TscbmMessage m;
  TscbmError e{};
  ASSERT_TRUE(parse_tscbm(blob, &m, &e)) << to_string(e);
  EXPECT_FALSE(m.has_pedestrian_fields);
  for (int i = 0; i < 16; ++i) EXPECT_EQ(m.blocks[static_cast<size_t>(i)].phase, i + 1);
  // No phase in two colours at once: the offsets are right.
  EXPECT_EQ(m.phase_reds & m.phase_greens, 0);
  EXPECT_EQ(m.phase_reds & m.phase_yellows, 0);
  EXPECT_EQ(m.phase_reds, 0xFFDD);
  EXPECT_EQ(m.phase_greens, 0x0022);  // phases 2 and 6: the main street's through movements
  EXPECT_EQ(m.phase_yellows, 0);
  EXPECT_EQ(m.dont_walks, 0xFFFF);
  EXPECT_EQ(m.walks, 0);
  EXPECT_EQ(m.overlap_reds, 0xFFFF);
  EXPECT_EQ(m.sequence, 4);
  EXPECT_EQ(m.hour, 1);
  EXPECT_EQ(m.minute, 32);
  EXPECT_EQ(m.second, 33);
  EXPECT_EQ(m.millisecond, 0);

  auto decoder = decoder_for(one_to_one_tscbm_mapping(8));
  std::array<SignalGroupState, kMaxSignalGroups> out{};
  ASSERT_EQ(decoder->decode(blob, 99, out), 8);
  for (int p = 1; p <= 8; ++p) {
    const SignalGroupState& g = out[static_cast<size_t>(p - 1)];
    EXPECT_EQ(g.group_id, p);
    EXPECT_EQ(g.updated_ns, 99);
    EXPECT_EQ(g.max_end_s, -1.0f) << "phase " << p;  // 65535: unknown
    if (p == 2 || p == 6) {
      EXPECT_EQ(g.color, SignalColor::kGreen) << "phase " << p;
      EXPECT_EQ(g.event_state, EventState::kProtectedMovementAllowed);
      EXPECT_EQ(g.min_end_s, 0.0f);  // may end now
    } else {
      EXPECT_EQ(g.color, SignalColor::kRed) << "phase " << p;
      EXPECT_EQ(g.event_state, EventState::kStopAndRemain);
      EXPECT_FLOAT_EQ(g.min_end_s, 4.0f) << "phase " << p;
    }
    EXPECT_EQ(g.likely_end_s, -1.0f);
  }
  // Pedestrian phase 4: don't walk, at least 4.0 s more.
  auto ped = decoder_for({{4, 20, TscbmOutput::kPedestrianPhase, Movement::kPedestrian, false}});
  ASSERT_EQ(ped->decode(blob, 0, out), 1);
  EXPECT_EQ(out[0].color, SignalColor::kRed);
  EXPECT_FLOAT_EQ(out[0].min_end_s, 4.0f);
  EXPECT_EQ(out[0].movement, Movement::kPedestrian);
}

TEST(Tscbm, CraftedShortAndLongMessages) {
  for (size_t size : {size_t{241}, size_t{245}}) {
    CraftedTscbm c(size);
    c.mask(0, 0b0101);  // phases 1, 3 red
    c.mask(1, 0b0010);  // phase 2 yellow
    c.mask(2, 0b1000);  // phase 4 green
    c.mask(9, 0b0001);  // phase 1 flashing
    c.time(2, 0, 35);
    c.time(2, 1, 35);
    c.time(4, 0, 100);
    c.time(4, 1, 450);
    c.mask(8, 0b1);    // overlap 1 (A) green
    c.time(1, 4, 12);  // overlap A min 1.2 s
    c.time(1, 5, kTscbmUnknownTime);
    c.bytes[235] = 77;                      // sequence
    if (size == 245) c.put16(241, 0x0008);  // pedestrian call on phase 4
    auto d = decoder_for({{1, 1, TscbmOutput::kVehiclePhase, Movement::kLeft, false},
                          {2, 2, TscbmOutput::kVehiclePhase, Movement::kStraight, true},
                          {4, 4, TscbmOutput::kVehiclePhase, Movement::kStraight, true},
                          {1, 9, TscbmOutput::kOverlap, Movement::kRight, false},
                          {5, 5, TscbmOutput::kVehiclePhase, Movement::kUnknown, false}});
    std::array<SignalGroupState, kMaxSignalGroups> out{};
    ASSERT_EQ(d->decode(c.bytes, 1, out), 5) << size;
    EXPECT_EQ(out[0].event_state, EventState::kStopThenProceed);  // flashing red
    EXPECT_EQ(out[1].event_state, EventState::kPermissiveClearance);
    EXPECT_FLOAT_EQ(out[1].likely_end_s, 3.5f);  // min == max: the end is fixed
    EXPECT_EQ(out[2].event_state, EventState::kPermissiveMovementAllowed);
    EXPECT_FLOAT_EQ(out[2].min_end_s, 10.0f);
    EXPECT_FLOAT_EQ(out[2].max_end_s, 45.0f);
    EXPECT_EQ(out[2].likely_end_s, -1.0f);
    EXPECT_EQ(out[3].group_id, 9);
    EXPECT_EQ(out[3].color, SignalColor::kGreen);
    EXPECT_FLOAT_EQ(out[3].min_end_s, 1.2f);
    EXPECT_EQ(out[4].event_state, EventState::kDark);  // nothing lit: no colour guessed
    EXPECT_EQ(out[4].color, SignalColor::kUnknown);
    EXPECT_EQ(d->last_message().sequence, 77);
    EXPECT_EQ(d->last_message().has_pedestrian_fields, size == 245);
    EXPECT_EQ(d->last_message().pedestrian_calls, size == 245 ? 8 : 0);
  }
}

TEST(Tscbm, BadMessagesAreCountedByCause) {
  auto d = decoder_for(one_to_one_tscbm_mapping(4));
  std::array<SignalGroupState, kMaxSignalGroups> out{};
  CraftedTscbm good(241);
  std::vector<uint8_t> shorter(good.bytes.begin(), good.bytes.end() - 1);
  std::vector<uint8_t> longer = good.bytes;
  longer.push_back(0);
  CraftedTscbm type(241);
  type.bytes[0] = 0xCE;
  CraftedTscbm count(241);
  count.bytes[1] = 8;
  CraftedTscbm phase(241);
  phase.bytes[CraftedTscbm::block(3)] = 9;
  for (const auto* bytes : {&shorter, &longer, &type.bytes, &count.bytes, &phase.bytes})
    EXPECT_EQ(d->decode(*bytes, 0, out), 0);
  EXPECT_EQ(d->decode(std::span<const uint8_t>{}, 0, out), 0);
  EXPECT_EQ(d->count(TscbmError::kWrongLength), 3u);
  EXPECT_EQ(d->count(TscbmError::kWrongType), 1u);
  EXPECT_EQ(d->count(TscbmError::kWrongBlockCount), 1u);
  EXPECT_EQ(d->count(TscbmError::kBadPhaseNumber), 1u);

  CraftedTscbm conflict(241);
  conflict.mask(0, 0b0011);  // phases 1, 2 red ...
  conflict.mask(2, 0b0001);  // ... and phase 1 green as well
  conflict.time(3, 0, 50);
  conflict.time(3, 1, 20);                          // phase 3: min above max
  ASSERT_EQ(d->decode(conflict.bytes, 0, out), 2);  // phases 2 and 4 survive
  EXPECT_EQ(out[0].group_id, 2);
  EXPECT_EQ(out[0].color, SignalColor::kRed);
  EXPECT_EQ(out[1].group_id, 4);
  EXPECT_EQ(d->count(TscbmError::kConflictingColor), 1u);
  EXPECT_EQ(d->count(TscbmError::kMinAboveMax), 1u);
  EXPECT_EQ(d->accepted_messages(), 1u);
}

TEST(Tscbm, MappingIsCheckedAtStartUp) {
  std::string error;
  const std::vector<TscbmMapping> zero{{0, 1, TscbmOutput::kVehiclePhase, Movement::kLeft, false}};
  EXPECT_FALSE(TscbmDecoder::create(zero, &error));
  EXPECT_NE(error.find("1..16"), std::string::npos);
  const std::vector<TscbmMapping> twice{{1, 3, TscbmOutput::kVehiclePhase, Movement::kLeft, false},
                                        {2, 3, TscbmOutput::kVehiclePhase, Movement::kLeft, false}};
  EXPECT_FALSE(TscbmDecoder::create(twice, &error));
  EXPECT_NE(error.find("twice"), std::string::npos);
}

TEST(Tscbm, MappingFromJson) {
  std::vector<TscbmMapping> mapping;
  std::string error;
  ASSERT_TRUE(parse_tscbm_mapping(R"([
      {"phase": 2, "group": 1, "movement": "straight"},
      {"phase": 1, "group": 2, "movement": "left", "permissive": true},
      {"phase": 4, "group": 9, "output": "pedestrian", "movement": "pedestrian"}])",
                                  &mapping, &error))
      << error;
  ASSERT_EQ(mapping.size(), 3u);
  EXPECT_EQ(mapping[0].number, 2);
  EXPECT_EQ(mapping[0].group_id, 1);
  EXPECT_EQ(mapping[0].movement, Movement::kStraight);
  EXPECT_EQ(mapping[0].output, TscbmOutput::kVehiclePhase);
  EXPECT_TRUE(mapping[1].permissive);
  EXPECT_EQ(mapping[2].output, TscbmOutput::kPedestrianPhase);
  auto d = decoder_for(mapping);
  std::array<SignalGroupState, kMaxSignalGroups> out{};
  ASSERT_EQ(d->decode(real_blob(), 0, out), 3);
  EXPECT_EQ(out[0].group_id, 1);
  EXPECT_EQ(out[0].color, SignalColor::kGreen);  // phase 2 drives group 1

  const std::pair<const char*, const char*> bad[] = {
      {"{}", "array"},
      {"[1]", "not an object"},
      {R"([{"group": 1}])", "\"phase\""},
      {R"([{"phase": 17, "group": 1}])", "\"phase\""},
      {R"([{"phase": 1, "group": -1}])", "\"group\""},
      {R"([{"phase": 1, "group": 1, "output": "tram"}])", "tram"},
      {R"([{"phase": 1, "group": 1, "movement": "sideways"}])", "sideways"},
      {R"([{"phase": 1, "group": 1, "permissive": 1}])", "permissive"},
      {R"([{"phase": 0, "group": 1}])", "1..16"},
      {R"([{"phase": 1, "group": 1}, {"phase": 2, "group": 1}])", "twice"},
      {"[{", "array"}};
  for (const auto& [text, expected] : bad) {
    EXPECT_FALSE(parse_tscbm_mapping(text, &mapping, &error)) << text;
    EXPECT_NE(error.find(expected), std::string::npos) << text << " -> " << error;
  }
  EXPECT_FALSE(load_tscbm_mapping("/nonexistent/map.json", &mapping, &error));
}

TEST(TscbmUdp, ReceivesTheBlobOverLoopbackAndDropsOversizedDatagrams) {
  std::string error;
  UdpSocket receiver;
  ASSERT_TRUE(receiver.open_receiver("127.0.0.1", 0, &error)) << error;
  ASSERT_NE(receiver.local_port(), 0);

  const int sender = socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(sender, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(receiver.local_port());
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  auto send_bytes = [&](const std::vector<uint8_t>& b) {
    ASSERT_EQ(
        sendto(sender, b.data(), b.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to),
        static_cast<ssize_t>(b.size()));
  };
  send_bytes(std::vector<uint8_t>(2000, 0xCD));  // larger than any TSCBM
  send_bytes(std::vector<uint8_t>(100, 0xCD));   // wrong length
  send_bytes(real_blob());
  close(sender);

  auto decoder = decoder_for(one_to_one_tscbm_mapping(8));
  std::array<uint8_t, 512> buffer{};
  std::array<SignalGroupState, kMaxSignalGroups> out{};
  int groups = 0;
  for (int i = 0; i < 50 && decoder->accepted_messages() == 0; ++i) {
    receiver.wait_readable(20);
    const size_t n = receiver.receive(buffer);
    if (n > 0) groups = decoder->decode(std::span(buffer).first(n), 0, out);
  }
  EXPECT_EQ(groups, 8);
  EXPECT_EQ(out[1].color, SignalColor::kGreen);
  EXPECT_EQ(receiver.counters().oversized, 1u);
  EXPECT_EQ(decoder->count(TscbmError::kWrongLength), 1u);
  EXPECT_EQ(receiver.receive(buffer), 0u);
}

// Issue 18: V2X-Hub's NTCIP 1202 test message carries second = 197 and was
// printed as 01:10:197.000 with no flag. Its phases still decode.
TEST(Tscbm, ATimeOfDayThatCannotBeIsFlaggedAndCountedThePhasesStillDecode) {
  std::vector<uint8_t> blob = real_blob();
  constexpr size_t kHour = 236, kMinute = 237, kSecond = 238, kMillisecond = 239;
  ASSERT_EQ(blob[kHour], 1);  // the offsets are the README's
  ASSERT_EQ(blob[kSecond], 33);
  auto decoder = decoder_for(one_to_one_tscbm_mapping(8));
  std::array<SignalGroupState, kMaxSignalGroups> out{};
  ASSERT_EQ(decoder->decode(blob, 1, out), 8);
  EXPECT_TRUE(decoder->last_message().time_of_day_valid);
  EXPECT_EQ(decoder->count(TscbmError::kBadTimeOfDay), 0u);

  blob[kMinute] = 10;
  blob[kSecond] = 197;
  TscbmMessage m;
  TscbmError e{};
  ASSERT_TRUE(parse_tscbm(blob, &m, &e));
  EXPECT_FALSE(m.time_of_day_valid);
  ASSERT_EQ(decoder->decode(blob, 2, out), 8);
  EXPECT_EQ(decoder->count(TscbmError::kBadTimeOfDay), 1u);
  EXPECT_EQ(out[1].color, SignalColor::kGreen);  // phase 2, as in the untouched blob
  EXPECT_EQ(out[0].color, SignalColor::kRed);
  EXPECT_STREQ(to_string(TscbmError::kBadTimeOfDay), "bad_time_of_day");

  for (const auto& [at, value] : {std::pair{kHour, 24}, {kMinute, 60}, {kSecond, 61}}) {
    std::vector<uint8_t> bad = real_blob();
    bad[at] = static_cast<uint8_t>(value);
    ASSERT_TRUE(parse_tscbm(bad, &m, &e));
    EXPECT_FALSE(m.time_of_day_valid) << at;
  }
  std::vector<uint8_t> leap = real_blob();
  leap[kSecond] = 60;  // a leap second can be
  leap[kMillisecond] = 0x03;
  leap[kMillisecond + 1] = 0xE7;  // 999
  ASSERT_TRUE(parse_tscbm(leap, &m, &e));
  EXPECT_TRUE(m.time_of_day_valid);
  leap[kMillisecond + 1] = 0xE8;  // 1000
  ASSERT_TRUE(parse_tscbm(leap, &m, &e));
  EXPECT_FALSE(m.time_of_day_valid);
}

}  // namespace
}  // namespace i2x::io
