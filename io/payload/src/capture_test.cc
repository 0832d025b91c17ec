#include "i2x/payload/capture.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "i2x/payload/prediction_encoder.h"
#include "test_frames.h"

namespace i2x::payload {
namespace {

std::vector<nlohmann::json> parse_lines(const std::string& text) {
  std::vector<nlohmann::json> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

class CaptureFile : public ::testing::Test {
 protected:
  void TearDown() override { std::filesystem::remove(path_); }
  std::filesystem::path path_ = std::filesystem::temp_directory_path() /
                                ("i2x_capture_test_" + std::to_string(::getpid()) + ".bin");
};

TEST_F(CaptureFile, DecodesEveryRecordIntoOneJsonLine) {
  const auto agents = testing::example_agents(8, 6, 50, 0.1f);
  const io::SignalSnapshot signal = testing::example_signal();
  EncoderConfig config;
  config.coding = PathCoding::kModes;  // the fragments these tests break or pin
  config.rsu_id = 77;
  config.cycle_byte_budget = 64 * 1200;
  PredictionEncoder encoder(config);
  ASSERT_EQ(encoder.encode(testing::example_frame(agents, &signal, 21, 6), nullptr),
            EncodeError::kOk);
  std::string error;
  {
    CaptureWriter capture;
    ASSERT_TRUE(capture.open(path_.string(), &error)) << error;
    ASSERT_TRUE(capture.write(encoder.fragment(0)));
    const std::vector<uint8_t> garbage(40, 0x5A);
    ASSERT_TRUE(capture.write(garbage));  // a bad record between good ones
    for (int f = 1; f < encoder.fragment_count(); ++f)
      ASSERT_TRUE(capture.write(encoder.fragment(f)));
  }
  std::ostringstream out;
  CaptureStats stats;
  ASSERT_TRUE(decode_capture_to_json_lines(path_.string(), out, &stats, &error)) << error;
  const auto lines = parse_lines(out.str());
  ASSERT_EQ(lines.size(), static_cast<size_t>(encoder.fragment_count() + 1));
  EXPECT_EQ(stats.records, lines.size());
  EXPECT_EQ(stats.rejected, 1u);
  EXPECT_EQ(stats.accepted, static_cast<uint64_t>(encoder.fragment_count()));
  EXPECT_FALSE(stats.truncated_tail);

  EXPECT_EQ(lines[1]["status"], "bad_identifier");
  EXPECT_EQ(lines[1]["record"], 1);
  size_t agents_seen = 0;
  for (const auto& line : lines) {
    if (line["status"] != "accepted") continue;
    EXPECT_EQ(line["rsu_id"], 77);
    EXPECT_EQ(line["cycle"], 21);
    EXPECT_EQ(line["fragment_count"], encoder.fragment_count());
    EXPECT_EQ(line["scene_probabilities"].size(), 6u);
    EXPECT_EQ(line["signal"]["groups"].size(), 4u);
    agents_seen += line["agents"].size();
  }
  EXPECT_EQ(agents_seen, agents.size());
  // Points are metres in the map frame, close to what went in.
  const auto& first = lines[0]["agents"][0];
  const AgentPrediction* source = nullptr;
  for (const auto& a : agents) {
    if (a.track_id == first["track_id"]) source = &a;
  }
  ASSERT_NE(source, nullptr);
  ASSERT_EQ(first["modes"][0]["points"].size(), 50u);
  EXPECT_NEAR(first["modes"][0]["points"][49][0].get<double>(), source->modes[0].points[49].x,
              0.06);
  EXPECT_NEAR(first["x"].get<double>(), source->pose.position.x, 0.006);
}

TEST_F(CaptureFile, TruncatedLastRecordGetsItsOwnErrorLine) {
  {
    std::ofstream f(path_, std::ios::binary);
    const char record[] = {5, 0, 0, 0, 1, 2};  // says 5 bytes, has 2
    f.write(record, sizeof record);
  }
  std::ostringstream out;
  CaptureStats stats;
  std::string error;
  ASSERT_TRUE(decode_capture_to_json_lines(path_.string(), out, &stats, &error));
  const auto lines = parse_lines(out.str());
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0]["status"], "truncated_record");
  EXPECT_TRUE(stats.truncated_tail);
}

TEST_F(CaptureFile, MissingFileIsAnError) {
  std::ostringstream out;
  std::string error;
  EXPECT_FALSE(decode_capture_to_json_lines("/nonexistent/capture.bin", out, nullptr, &error));
  EXPECT_NE(error.find("cannot open"), std::string::npos);
}

}  // namespace
}  // namespace i2x::payload
