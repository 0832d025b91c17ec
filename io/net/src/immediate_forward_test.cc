#include "i2x/io/immediate_forward.h"

#include <gtest/gtest.h>

#include <map>
#include <optional>
#include <random>
#include <sstream>
#include <vector>

#include "i2x/io/udp_socket.h"

namespace i2x::io {
namespace {

// An independent reading of the RSU 4.1 IFM text: the twelve fields in the
// specification's order, one "Key=Value" a line, the payload decoded from hex.
struct ParsedIfm {
  std::map<std::string, std::string> fields;
  std::vector<uint8_t> payload;
};

std::optional<ParsedIfm> parse_ifm(std::string_view text) {
  static const std::vector<std::string> kOrder = {
      "Version",    "Type",          "PSID",         "Priority",  "TxMode",     "TxChannel",
      "TxInterval", "DeliveryStart", "DeliveryStop", "Signature", "Encryption", "Payload"};
  ParsedIfm out;
  std::istringstream in{std::string(text)};
  std::string line;
  size_t i = 0;
  while (std::getline(in, line)) {
    const size_t eq = line.find('=');
    if (eq == std::string::npos || i >= kOrder.size() || line.substr(0, eq) != kOrder[i]) {
      return std::nullopt;
    }
    out.fields[kOrder[i++]] = line.substr(eq + 1);
  }
  if (i != kOrder.size() || text.empty() || text.back() != '\n') return std::nullopt;
  const std::string& hex = out.fields["Payload"];
  if (hex.size() % 2 != 0) return std::nullopt;
  for (size_t k = 0; k < hex.size(); k += 2) {
    out.payload.push_back(static_cast<uint8_t>(std::stoul(hex.substr(k, 2), nullptr, 16)));
  }
  return out;
}

TEST(ImmediateForward, WritesTheTwelveFieldsAndTheFragmentAsHex) {
  ImmediateForwardWriter writer;
  ImmediateForwardConfig config;
  config.psid = 0x8002;
  config.tx_channel = 172;
  config.priority = 5;
  std::string error;
  ASSERT_TRUE(writer.configure(config, &error)) << error;
  const std::vector<uint8_t> fragment = {0x00, 0x01, 0xAB, 0xFF, 0x7E};
  const std::string_view text = writer.format(fragment);
  EXPECT_EQ(text,
            "Version=0.7\nType=I2XPRED\nPSID=0x8002\nPriority=5\nTxMode=CONT\nTxChannel=172\n"
            "TxInterval=0\nDeliveryStart=\nDeliveryStop=\nSignature=False\nEncryption=False\n"
            "Payload=0001ABFF7E\n");
  const auto parsed = parse_ifm(text);
  ASSERT_TRUE(parsed);
  EXPECT_EQ(parsed->payload, fragment);
}

TEST(ImmediateForward, RoundTripsRandomFragmentsUpToTheLimit) {
  ImmediateForwardWriter writer;
  ImmediateForwardConfig config;
  config.tx_mode = RadioTxMode::kAlternating;
  config.signature = true;
  ASSERT_TRUE(writer.configure(config, nullptr));
  std::mt19937 rng(7);
  for (const size_t n : {size_t{1}, size_t{2}, size_t{1200}, writer.max_fragment_bytes()}) {
    std::vector<uint8_t> fragment(n);
    for (auto& b : fragment) b = static_cast<uint8_t>(rng());
    const std::string_view text = writer.format(fragment);
    ASSERT_FALSE(text.empty()) << n;
    EXPECT_LE(text.size(), ImmediateForwardWriter::kMaxMessageBytes);
    const auto parsed = parse_ifm(text);
    ASSERT_TRUE(parsed) << n;
    EXPECT_EQ(parsed->fields.at("TxMode"), "ALT");
    EXPECT_EQ(parsed->fields.at("Signature"), "True");
    EXPECT_EQ(parsed->payload, fragment);
  }
}

TEST(ImmediateForward, RefusesEmptyAndOverLongFragments) {
  ImmediateForwardWriter writer;
  ASSERT_TRUE(writer.configure({}, nullptr));
  EXPECT_GE(writer.max_fragment_bytes(), 1900u);
  EXPECT_TRUE(writer.format({}).empty());
  const std::vector<uint8_t> too_long(writer.max_fragment_bytes() + 1, 0x55);
  EXPECT_TRUE(writer.format(too_long).empty());
}

TEST(ImmediateForward, RefusesConfigurationsARadioCannotTake) {
  const auto bad = [](auto edit) {
    ImmediateForwardConfig c;
    edit(c);
    ImmediateForwardWriter writer;
    std::string error;
    const bool ok = writer.configure(c, &error);
    EXPECT_TRUE(writer.format(std::vector<uint8_t>{1, 2, 3}).empty());
    return !ok && !error.empty();
  };
  EXPECT_TRUE(bad([](ImmediateForwardConfig& c) { c.priority = 8; }));
  EXPECT_TRUE(bad([](ImmediateForwardConfig& c) { c.priority = -1; }));
  EXPECT_TRUE(bad([](ImmediateForwardConfig& c) { c.tx_channel = 171; }));
  EXPECT_TRUE(bad([](ImmediateForwardConfig& c) { c.tx_channel = 185; }));
  EXPECT_TRUE(bad([](ImmediateForwardConfig& c) { c.psid = 0xF0000000; }));
  EXPECT_TRUE(bad([](ImmediateForwardConfig& c) { c.type = ""; }));
  EXPECT_TRUE(bad([](ImmediateForwardConfig& c) { c.type = "A\nPayload=00"; }));
  EXPECT_TRUE(bad([](ImmediateForwardConfig& c) { c.tx_interval_ms = -5; }));
}

TEST(ImmediateForward, ReachesARadioOnLoopbackBitForBit) {
  UdpSocket radio, rsu;
  std::string error;
  ASSERT_TRUE(radio.open_receiver("127.0.0.1", 0, &error)) << error;
  ASSERT_TRUE(rsu.open_sender("127.0.0.1", radio.local_port(), &error)) << error;
  ImmediateForwardWriter writer;
  ASSERT_TRUE(writer.configure({}, nullptr));
  std::vector<uint8_t> fragment(1200);
  for (size_t i = 0; i < fragment.size(); ++i) fragment[i] = static_cast<uint8_t>(i * 37);
  const std::string_view text = writer.format(fragment);
  ASSERT_TRUE(rsu.send({reinterpret_cast<const uint8_t*>(text.data()), text.size()}));
  ASSERT_TRUE(radio.wait_readable(2000));
  std::vector<uint8_t> datagram(ImmediateForwardWriter::kMaxMessageBytes);
  const size_t n = radio.receive(datagram);
  const auto parsed = parse_ifm({reinterpret_cast<const char*>(datagram.data()), n});
  ASSERT_TRUE(parsed);
  EXPECT_EQ(parsed->payload, fragment);
}

}  // namespace
}  // namespace i2x::io
