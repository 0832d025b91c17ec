#include "i2x/runtime/board_profile.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace i2x::runtime {
namespace {

const std::string kProfiles = std::string(I2X_SOURCE_DIR) + "/boards/profiles/";

std::string write_temp(const std::string& text) {
  const auto path =
      std::filesystem::temp_directory_path() /
      ("i2x_profile_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
       ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".toml");
  std::ofstream(path) << text;
  return path.string();
}

constexpr const char* kValid = R"(
[board]
name = "t"
arch = "aarch64"
[model]
n_max = 128
numeric = "fixed"
threads = 1
[signal]
can_interface = "can1"
[v2x]
mtu = 1398
[cycle]
period_ms = 100
deadline_ms = 80
)";

TEST(BoardProfile, EveryCommittedProfileLoads) {
  int loaded = 0;
  for (const auto& entry : std::filesystem::directory_iterator(kProfiles)) {
    if (entry.path().extension() != ".toml") continue;
    BoardProfile p;
    std::string error;
    EXPECT_TRUE(load_board_profile(entry.path().string(), &p, &error)) << error;
    EXPECT_EQ(p.name, entry.path().stem().string());
    ++loaded;
  }
  EXPECT_GE(loaded, 5);
}

TEST(BoardProfile, ReadsEveryField) {
  BoardProfile p;
  std::string error;
  ASSERT_TRUE(load_board_profile(write_temp(kValid), &p, &error)) << error;
  EXPECT_EQ(p.arch, "aarch64");
  EXPECT_EQ(p.n_max, 128);
  EXPECT_EQ(p.numeric, NumericPath::kFixed);
  EXPECT_EQ(p.can_interface, "can1");
  EXPECT_EQ(p.mtu, 1398);
  EXPECT_EQ(p.deadline_ms, 80);
}

TEST(BoardProfile, ErrorsNameFileKeyAndValue) {
  struct Case {
    std::string from, to, expect;
  };
  const Case cases[] = {
      {"n_max = 128", "n_max = 0", "model.n_max: 0 outside [1, 1024]"},
      {"n_max = 128", "n_max = \"many\"", "model.n_max: must be an integer"},
      {"numeric = \"fixed\"", "numeric = \"double\"", "model.numeric: 'double'"},
      {"mtu = 1398", "", "v2x.mtu: missing"},
      {"deadline_ms = 80", "deadline_ms = 120", "cycle.deadline_ms: longer than"},
      {"[cycle]", "[cycle", ":"},  // TOML syntax error: file:line
  };
  for (const auto& c : cases) {
    std::string text = kValid;
    text.replace(text.find(c.from), c.from.size(), c.to);
    const std::string path = write_temp(text);
    BoardProfile p;
    std::string error;
    EXPECT_FALSE(load_board_profile(path, &p, &error)) << c.to;
    EXPECT_NE(error.find(path), std::string::npos) << error;
    EXPECT_NE(error.find(c.expect), std::string::npos) << error;
  }
  BoardProfile p;
  std::string error;
  EXPECT_FALSE(load_board_profile("/nonexistent/profile.toml", &p, &error));
  EXPECT_NE(error.find("/nonexistent/profile.toml"), std::string::npos);
}

// issue 18, defect 10: 65507 passed the range check but is beyond what the
// encoder takes (kMaxMtu), so every cycle was an encode error.
TEST(BoardProfile, AnMtuBeyondTheEncodersIsRefused) {
  std::string text = kValid;
  text.replace(text.find("mtu = 1398"), 10, "mtu = 65507");
  BoardProfile p;
  std::string error;
  EXPECT_FALSE(load_board_profile(write_temp(text), &p, &error));
  EXPECT_NE(error.find("v2x.mtu"), std::string::npos) << error;
  EXPECT_NE(error.find("65000"), std::string::npos) << error;
}

}  // namespace
}  // namespace i2x::runtime
