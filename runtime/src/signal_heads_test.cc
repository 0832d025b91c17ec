#include "i2x/runtime/signal_heads.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <tuple>
#include <vector>

namespace i2x::runtime {
namespace {

namespace fs = std::filesystem;
const fs::path kDemo = fs::path(I2X_SOURCE_DIR) / "sim/sample/recordings/demo_medium_0_sparse_r0";

SignalHeadTable demo_heads(SceneMap* map) {
  std::string error;
  EXPECT_TRUE(load_map_json((kDemo / "map.json").string(), map, &error)) << error;
  SignalHeadTable table;
  EXPECT_TRUE(load_signal_heads_csv((kDemo / "traffic_lights.csv").string(), *map, &table, &error))
      << error;
  return table;
}

TEST(SignalHeads, TheRecordingsHeadsInLoaderOrderWithTheMapsGroups) {
  SceneMap map;
  const SignalHeadTable t = demo_heads(&map);
  ASSERT_EQ(t.heads.size(), 16u);
  // The CSV's first four rows: (lane, movement) -> the connector's group.
  EXPECT_EQ(t.heads[0].lane_id, "a0_in_1");
  EXPECT_EQ(t.heads[0].direction, 1);
  EXPECT_EQ(t.heads[0].signal_group, 1);
  EXPECT_FLOAT_EQ(t.heads[0].x, 13.75f);
  EXPECT_FLOAT_EQ(t.heads[0].y, 6.5f);
  EXPECT_EQ(t.heads[1].lane_id, "a0_in_3");
  EXPECT_EQ(t.heads[1].direction, 2);
  EXPECT_EQ(t.heads[1].signal_group, 2);
  EXPECT_EQ(t.heads[2].direction, 3);
  EXPECT_EQ(t.heads[2].signal_group, 3);
  EXPECT_EQ(t.heads[3].direction, 4);
  EXPECT_EQ(t.heads[3].signal_group, 2);  // the U-turn shares the left turn's group
  for (const SignalHead& h : t.heads) EXPECT_GT(h.signal_group, 0) << h.lane_id;
  // Red now: the first rows give green 30 s and yellow 3 s.
  EXPECT_FLOAT_EQ(t.nominal_s[0][3], 30.0f);
  EXPECT_FLOAT_EQ(t.nominal_s[0][2], 3.0f);
  EXPECT_FLOAT_EQ(t.nominal_s[0][1], -1.0f);
}

io::SignalSnapshot snapshot_with(int group, io::SignalColor color, float likely_end_s) {
  io::SignalSnapshot s;
  s.controller_stale = false;
  s.groups[static_cast<size_t>(group - 1)].group_id = static_cast<uint8_t>(group);
  s.groups[static_cast<size_t>(group - 1)].color = color;
  s.groups[static_cast<size_t>(group - 1)].likely_end_s = likely_end_s;
  return s;
}

TEST(SignalHeads, SnapshotsBecomeColourSequencesWithLearnedDurations) {
  SignalHeadTable t;
  t.heads = {{1.0f, 2.0f, 1, "a", 1}, {3.0f, 4.0f, 2, "b", 0}};
  t.nominal_s = {{-1.0f, -1.0f, 3.0f, 30.0f}, {-1.0f, -1.0f, -1.0f, -1.0f}};
  SignalHeadStates states(t, 90.0f);
  states.update(snapshot_with(1, io::SignalColor::kRed, 12.5f));
  HeadLight h = states.lights()[0];
  EXPECT_EQ(h.color, (std::array<uint8_t, 3>{1, 3, 2}));
  EXPECT_FLOAT_EQ(h.remaining[0], 12.5f);
  EXPECT_FLOAT_EQ(h.remaining[1], 30.0f);  // nominal green
  EXPECT_EQ(states.lights()[1].color[0], 0) << "group 0 is never guessed";
  // Green starts: its first likely end is learned; yellow's next is red, unknown.
  states.update(snapshot_with(1, io::SignalColor::kGreen, 28.0f));
  states.update(snapshot_with(1, io::SignalColor::kYellow, 3.0f));
  h = states.lights()[0];
  EXPECT_EQ(h.color, (std::array<uint8_t, 3>{2, 1, 3}));
  EXPECT_FLOAT_EQ(h.remaining[1], 90.0f);
  EXPECT_EQ(states.counters().next_duration_unknown, 1u);
  states.update(snapshot_with(1, io::SignalColor::kRed, 60.0f));
  states.update(snapshot_with(1, io::SignalColor::kGreen, 27.9f));
  states.update(snapshot_with(1, io::SignalColor::kYellow, 2.9f));
  h = states.lights()[0];
  EXPECT_FLOAT_EQ(h.remaining[1], 60.0f) << "red learned from its first cycle";
  EXPECT_EQ(states.counters().durations_learned, 5u);
  // A silent controller: every head unknown.
  io::SignalSnapshot stale = snapshot_with(1, io::SignalColor::kRed, 5.0f);
  stale.controller_stale = true;
  states.update(stale);
  EXPECT_EQ(states.lights()[0].color[0], 0);
}

TEST(SignalHeads, MalformedCsvIsAClearError) {
  const fs::path p = fs::temp_directory_path() / "i2x_signal_heads_bad.csv";
  std::ofstream(p) << "timestamp,x,y\n1,2,3\n";
  SceneMap map;
  SignalHeadTable t;
  std::string error;
  EXPECT_FALSE(load_signal_heads_csv(p.string(), map, &t, &error));
  EXPECT_NE(error.find("missing column"), std::string::npos) << error;
  EXPECT_FALSE(load_signal_heads_csv("/nonexistent.csv", map, &t, &error));
}

// issue 18, defect 7: these loaded silently (0 heads, lights masked; a NaN
// head moved predictions by up to 48.7 m).
TEST(SignalHeads, EmptyShortOrNonNumericRowsAreRefusedWithFileAndLine) {
  SceneMap map;
  std::string error;
  ASSERT_TRUE(load_map_json((kDemo / "map.json").string(), &map, &error)) << error;
  const std::string header =
      "city,timestamp,x,y,direction,lane_id,color_1,remain_1,color_2,remain_2,color_3,remain_3,"
      "intersect_id\n";
  const std::string good = "c,1.0,13.75,6.5,STRAIGHT,a0_in_1,RED,5,GREEN,20,YELLOW,3,1\n";
  const std::vector<std::tuple<std::string, std::string, std::string>> cases = {
      {header, "no signal-head rows", ""},
      {header + good + "c,1.0,13.75\n", "3 cells", ":3:"},
      {header + "c,1.0,abc,6.5,STRAIGHT,a0_in_1,RED,5,GREEN,20,YELLOW,3,1\n", "x 'abc'", ":2:"},
      {header + "c,1.0,1,nan,STRAIGHT,a0_in_1,RED,5,GREEN,20,YELLOW,3,1\n", "y 'nan'", ":2:"},
      {header + "c,1.0,1e300,6.5,STRAIGHT,a0_in_1,RED,5,GREEN,20,YELLOW,3,1\n", "x '1e300'", ":2:"},
      {header + "c,1.0,12x,6.5,STRAIGHT,a0_in_1,RED,5,GREEN,20,YELLOW,3,1\n", "x '12x'", ":2:"},
      {header + good + "c,1.0,1,2,SIDEWAYS,a0_in_1,RED,5,GREEN,20,YELLOW,3,1\n", "direction",
       ":3:"},
  };
  int i = 0;
  for (const auto& [text, want, line] : cases) {
    const fs::path p =
        fs::temp_directory_path() / ("i2x_heads_case_" + std::to_string(i++) + ".csv");
    std::ofstream(p) << text;
    SignalHeadTable t;
    EXPECT_FALSE(load_signal_heads_csv(p.string(), map, &t, &error)) << text;
    EXPECT_NE(error.find(want), std::string::npos) << error;
    EXPECT_NE(error.find(p.string() + line), std::string::npos) << error;
  }
  const fs::path p = fs::temp_directory_path() / "i2x_heads_case_good.csv";
  std::ofstream(p) << header + good;
  SignalHeadTable t;
  ASSERT_TRUE(load_signal_heads_csv(p.string(), map, &t, &error)) << error;
  ASSERT_EQ(t.heads.size(), 1u);
  EXPECT_EQ(t.heads[0].signal_group, 1);
}

TEST(SignalHeads, EveryCommittedRecordingsHeadsLoad) {
  int loaded = 0;
  for (const auto& dir : fs::directory_iterator(kDemo.parent_path())) {
    if (!fs::exists(dir.path() / "traffic_lights.csv")) continue;
    SceneMap map;
    std::string error;
    ASSERT_TRUE(load_map_json((dir.path() / "map.json").string(), &map, &error)) << error;
    SignalHeadTable t;
    EXPECT_TRUE(
        load_signal_heads_csv((dir.path() / "traffic_lights.csv").string(), map, &t, &error))
        << error;
    ++loaded;
  }
  EXPECT_GE(loaded, 2);
}

}  // namespace
}  // namespace i2x::runtime
