#include "i2x/io/inspect.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "i2x/io/serial_protocol.h"
#include "i2x/io/signal_can_codec.h"

namespace i2x::io {
namespace {

using nlohmann::json;

std::vector<json> lines_of(const std::string& text) {
  std::vector<json> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) out.push_back(json::parse(line));  // each line is JSON
  return out;
}

std::string temp_file(const std::string& name, const std::string& bytes) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

std::string candump_line(double t, const CanFrame& f) {
  char head[64];
  std::snprintf(head, sizeof head, "(%.6f) can0 %03X#%s", t, f.id, f.fd ? "#0" : "");
  std::string s = head;
  for (int i = 0; i < f.length; ++i) {
    char b[3];
    std::snprintf(b, sizeof b, "%02X", f.data[static_cast<size_t>(i)]);
    s += b;
  }
  return s + "\n";
}

SignalCanCodec make_codec() {
  std::string error;
  return *SignalCanCodec::create(*load_dbc(I2X_SIGNAL_DBC).dbc, &error);
}

TEST(Inspect, CandumpLogBecomesOneJsonLinePerFrame) {
  const SignalCanCodec codec = make_codec();
  SignalGroupState g;
  g.group_id = 3;
  g.event_state = EventState::kProtectedMovementAllowed;
  g.movement = Movement::kLeft;
  g.likely_end_s = 12.5f;
  std::string log = candump_line(10.0, codec.encode_heartbeat({1, 1, 8, 3.0f}));
  log += candump_line(10.01, codec.encode_state(g));
  log += "(10.02) can0 300#01\n";  // wrong DLC
  log += "not a candump line\n";
  log += candump_line(10.03, codec.encode_state_fd(std::vector<SignalGroupState>{g}));
  std::ostringstream out, err;
  ASSERT_TRUE(inspect_candump(temp_file("log.txt", log), I2X_SIGNAL_DBC, out, err)) << err.str();
  const auto lines = lines_of(out.str());
  ASSERT_EQ(lines.size(), 6u) << out.str();
  EXPECT_EQ(lines[0]["heartbeat"]["num_groups"], 8);
  EXPECT_EQ(lines[1]["id"], 768);
  EXPECT_EQ(lines[1]["groups"][0]["group"], 3);
  EXPECT_EQ(lines[1]["groups"][0]["color"], "GREEN");
  EXPECT_EQ(lines[1]["groups"][0]["movement"], "left");
  EXPECT_NEAR(lines[1]["groups"][0]["likely_end_s"].get<double>(), 12.5, 1e-4);
  EXPECT_TRUE(lines[1]["groups"][0]["max_end_s"].is_null());
  EXPECT_EQ(lines[2]["error"], "wrong_length");
  EXPECT_EQ(lines[3]["error"], "candump_bad_timestamp");
  EXPECT_EQ(lines[4]["fd"], true);
  EXPECT_EQ(lines[4]["groups"].size(), 1u);
  EXPECT_EQ(lines[5]["summary"]["frames"], 4);
  EXPECT_EQ(lines[5]["summary"]["accepted"], 3);
  EXPECT_EQ(lines[5]["summary"]["errors"]["wrong_length"], 1);
  EXPECT_EQ(lines[5]["summary"]["errors"]["candump_bad_timestamp"], 1);
}

TEST(Inspect, TscbmBlobBecomesOneJsonLinePerPhase) {
  std::ostringstream out, err;
  ASSERT_TRUE(
      inspect_tscbm(std::string(I2X_SHARED_DATA) + "/tscbm/spat_1721238398773.bin", "", out, err))
      << err.str();
  const auto lines = lines_of(out.str());
  ASSERT_EQ(lines.size(), 18u);  // message, 16 phases, summary
  EXPECT_EQ(lines[0]["message"]["sequence"], 4);
  EXPECT_EQ(lines[0]["message"]["time"], "01:32:33.000");
  EXPECT_EQ(lines[1]["phase"], 1);
  EXPECT_EQ(lines[1]["vehicle"]["color"], "RED");
  EXPECT_NEAR(lines[1]["vehicle"]["min_end_s"].get<double>(), 4.0, 1e-6);
  EXPECT_TRUE(lines[1]["vehicle"]["max_end_s"].is_null());
  EXPECT_EQ(lines[2]["vehicle"]["color"], "GREEN");
  EXPECT_EQ(lines[4]["pedestrian"]["color"], "RED");  // don't walk
  EXPECT_EQ(lines[17]["summary"]["errors"].size(), 0u);
}

// Issue 18: second = 197 was printed as 01:10:197.000 with no flag.
TEST(Inspect, TscbmTimeOfDayThatCannotBeIsFlagged) {
  std::ifstream in(std::string(I2X_SHARED_DATA) + "/tscbm/spat_1721238398773.bin",
                   std::ios::binary);
  std::string blob{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  blob[238] = static_cast<char>(197);  // second
  const std::string path = temp_file("bad_time.bin", blob);
  const std::string site = temp_file("m.json", R"([{"phase": 2, "group": 2}])");
  for (const std::string& mapping : {std::string(), site}) {
    std::ostringstream out, err;
    ASSERT_TRUE(inspect_tscbm(path, mapping, out, err)) << err.str();
    const auto lines = lines_of(out.str());
    EXPECT_EQ(lines[0]["message"]["time"], "01:32:197.000");
    EXPECT_EQ(lines[0]["message"]["time_error"], "bad_time_of_day");
    EXPECT_EQ(lines.back()["summary"]["errors"]["bad_time_of_day"], 1);
    EXPECT_EQ(lines.back()["summary"]["errors"].size(), 1u);  // no phase blamed for it
    // Phase 2 as in the untouched blob.
    const json& phase2 = mapping.empty() ? lines[2]["vehicle"] : lines[1];
    EXPECT_EQ(phase2["color"], "GREEN");
  }
}

TEST(Inspect, TscbmWithASiteMappingGivesOneLinePerGroup) {
  const std::string mapping =
      temp_file("mapping.json",
                R"([{"phase": 2, "group": 5, "movement": "straight"}, {"phase": 1, "group": 6}])");
  std::ostringstream out, err;
  ASSERT_TRUE(inspect_tscbm(std::string(I2X_SHARED_DATA) + "/tscbm/spat_1721238398773.bin", mapping,
                            out, err))
      << err.str();
  const auto lines = lines_of(out.str());
  ASSERT_EQ(lines.size(), 4u);  // message, 2 groups, summary
  EXPECT_EQ(lines[1]["group"], 5);
  EXPECT_EQ(lines[1]["phase"], 2);
  EXPECT_EQ(lines[1]["color"], "GREEN");
  EXPECT_EQ(lines[1]["movement"], "straight");
  EXPECT_EQ(lines[2]["group"], 6);
  EXPECT_EQ(lines[2]["color"], "RED");
}

TEST(Inspect, SerialCaptureBecomesOneJsonLinePerFrame) {
  const SignalCanCodec codec = make_codec();
  SignalGroupState g;
  g.group_id = 7;
  g.event_state = EventState::kStopAndRemain;
  std::vector<uint8_t> records(16);
  codec.encode_record(g, std::span(records).first(8));
  g.group_id = 8;
  codec.encode_record(g, std::span(records).subspan(8, 8));
  std::vector<uint8_t> capture{0x00, 0xFF};  // noise before the first frame
  std::vector<uint8_t> frame(static_cast<size_t>(kSerialMaxFrame));
  frame.resize(static_cast<size_t>(encode_serial_frame(1, records, frame)));
  capture.insert(capture.end(), frame.begin(), frame.end());
  std::vector<uint8_t> bad = frame;
  bad[6] ^= 1;
  capture.insert(capture.end(), bad.begin(), bad.end());
  frame.resize(static_cast<size_t>(kSerialMaxFrame));
  frame.resize(static_cast<size_t>(encode_serial_frame(2, records, frame)));
  capture.insert(capture.end(), frame.begin(), frame.end());
  std::ostringstream out, err;
  ASSERT_TRUE(inspect_serial(temp_file("serial.bin", std::string(capture.begin(), capture.end())),
                             I2X_SIGNAL_DBC, out, err))
      << err.str();
  const auto lines = lines_of(out.str());
  ASSERT_EQ(lines.size(), 3u) << out.str();
  EXPECT_EQ(lines[0]["sequence"], 1);
  EXPECT_EQ(lines[0]["groups"][1]["group"], 8);
  EXPECT_EQ(lines[0]["groups"][1]["color"], "RED");
  EXPECT_EQ(lines[1]["sequence"], 2);
  EXPECT_EQ(lines[2]["summary"]["frames"], 2);
  EXPECT_EQ(lines[2]["summary"]["groups"], 4);
  EXPECT_EQ(lines[2]["summary"]["errors"]["bad_crc"], 1);
}

int run(std::vector<const char*> args, std::string* out_text) {
  constexpr InspectSubcommand kSubcommands[] = {add_can_subcommand, add_tscbm_subcommand,
                                                add_serial_subcommand};
  args.insert(args.begin(), "i2x-inspect");
  std::ostringstream out, err;
  const int status =
      run_inspect(static_cast<int>(args.size()), args.data(), kSubcommands, out, err);
  *out_text = out.str() + err.str();
  return status;
}

TEST(Inspect, CommandLineRunsSubcommandsAndRejectsBadUse) {
  std::string text;
  const std::string blob = std::string(I2X_SHARED_DATA) + "/tscbm/spat_1721238398773.bin";
  EXPECT_EQ(run({"tscbm", blob.c_str()}, &text), 0);
  EXPECT_EQ(lines_of(text).size(), 18u);
  EXPECT_NE(run({}, &text), 0);  // a subcommand is required
  EXPECT_NE(run({"frobnicate"}, &text), 0);
  EXPECT_NE(run({"can"}, &text), 0);  // neither a log nor an interface
  EXPECT_NE(text.find("--interface"), std::string::npos);
  // Live mode: on this host there is no AF_CAN; in the HIL VM no such interface.
  EXPECT_EQ(run({"can", "--interface", "i2x-nosuch0", "--count", "1"}, &text), 1);
  EXPECT_TRUE(text.find("PF_CAN") != std::string::npos ||
              text.find("i2x-nosuch0") != std::string::npos)
      << text;
  EXPECT_NE(run({"can", "/nonexistent.log"}, &text), 0);
  EXPECT_NE(text.find("/nonexistent.log"), std::string::npos);
}

}  // namespace
}  // namespace i2x::io
