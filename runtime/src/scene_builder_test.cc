// The scene builder against the exporter's golden scenes: each raw scene goes
// the runtime's way (observations into the TrackTable step by step, the map
// JSON, one HeadLight per head) and every input tensor must equal the golden
// in_*.bin: 1e-5 on floats, indices and masks exactly.
#include "i2x/runtime/scene_builder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "golden_scene.h"
#include "i2x/testing/allocation_counter.h"
#include "i2x/testing/golden_tensors.h"

namespace i2x::runtime {
namespace {

namespace fs = std::filesystem;

bool exact_tensor(const std::string& name) {
  return name.find("index") != std::string::npos || name.find("mask") != std::string::npos;
}

TEST(SceneBuilderGolden, EveryGoldenSceneThroughTheRuntimePathMatchesTheExporter) {
  const ModelCard c = card();
  const auto dirs = golden_scenes();
  ASSERT_EQ(dirs.size(), 8u);
  auto builder = std::make_unique<SceneBuilder>(c);
  double worst = 0.0;
  int compared = 0;
  for (const fs::path& dir : dirs) {
    SCOPED_TRACE(dir.filename().string());
    GoldenScene g = replay_scene(dir, c);
    std::string error;
    ASSERT_TRUE(builder->build_map(g.map, g.heads, &error)) << error;
    FrameStats stats;
    uint64_t allocations = 0;
    {
      i2x::testing::CountAllocations scope;
      stats = builder->build_frame(*g.table, g.lights, c.sizes.n_max);
      allocations = scope.count();
    }
    EXPECT_EQ(allocations, 0u);
    const auto info = nlohmann::json::parse(std::ifstream(dir / "info.json"));
    EXPECT_EQ(stats.agents, info["agents"].get<int>());
    EXPECT_EQ(stats.cut, info["agents_cut"].get<int>());
    for (int r = 0; r < stats.agents; ++r) {
      EXPECT_EQ(g.table->track_id(builder->row_slots()[static_cast<size_t>(r)]),
                info["agent_ids"][static_cast<size_t>(r)].get<uint32_t>());
    }
    for (const SceneBuilder::TensorView& t : builder->tensors()) {
      SCOPED_TRACE(t.name);
      if (t.is_int64) {
        const auto want =
            testing::load_golden_tensor<int64_t>(dir, "inputs.json", t.name, t.elements);
        const auto* got = static_cast<const int64_t*>(t.data);
        size_t bad = 0;
        for (size_t i = 0; i < t.elements; ++i) bad += got[i] != want[i];
        EXPECT_EQ(bad, 0u);
      } else {
        const auto want =
            testing::load_golden_tensor<float>(dir, "inputs.json", t.name, t.elements);
        const auto* got = static_cast<const float*>(t.data);
        double diff = 0.0;
        size_t first_bad = t.elements;
        for (size_t i = 0; i < t.elements; ++i) {
          const double d = std::fabs(double{got[i]} - double{want[i]});
          if (!(d <= diff)) diff = d;
          if (std::isnan(got[i]) || (exact_tensor(t.name) && d != 0.0) ||
              (!exact_tensor(t.name) && d > 1e-5)) {
            if (first_bad == t.elements) first_bad = i;
          }
        }
        EXPECT_EQ(first_bad, t.elements)
            << "first bad element " << first_bad << ": got "
            << (first_bad < t.elements ? got[first_bad] : 0.0f) << " want "
            << (first_bad < t.elements ? want[first_bad] : 0.0f);
        EXPECT_LE(diff, exact_tensor(t.name) ? 0.0 : 1e-5);
        worst = std::max(worst, diff);
      }
      ++compared;
    }
  }
  EXPECT_EQ(compared, 8 * 19);
  std::printf("scene builder vs exporter on %zu golden scenes: %d tensors, max abs %.2e\n",
              dirs.size(), compared, worst);
}

// A small hand-made intersection for the untrusted-input cases.
SceneMap cross_map() {
  SceneMap m;
  m.present = true;
  m.center = {0.0f, 0.0f};
  m.diameter = 30.0;
  MapLane in;
  in.id = "east_in";
  in.centerline = {{60.0, 2.0}, {15.0, 2.0}};
  MapLane conn;
  conn.id = "east_in>west_out";
  conn.centerline = {{15.0, 2.0}, {-15.0, 2.0}};
  conn.is_intersection = true;
  conn.has_traffic_control = true;
  conn.turn_direction = 1;
  conn.predecessors = {"east_in"};
  conn.signal_group = 3;
  m.lanes = {in, conn};
  std::sort(m.lanes.begin(), m.lanes.end(),
            [](const MapLane& a, const MapLane& b) { return a.id < b.id; });
  return m;
}

AgentObservation agent(uint32_t id, float x, float y) {
  AgentObservation o;
  o.id = id;
  o.type = AgentType::kCar;
  o.x = x;
  o.y = y;
  o.theta = 3.14159f;
  o.v_x = -5.0f;
  o.length = 4.5f;
  o.width = 1.8f;
  return o;
}

TEST(SceneBuilderInput, NanPoseIsRejectedAndTheFrameStaysFinite) {
  const ModelCard c = card();
  SceneBuilder b(c);
  std::string error;
  ASSERT_TRUE(b.build_map(cross_map(), {}, &error)) << error;
  TrackTableConfig tc;
  tc.capacity = c.sizes.n_max;
  tc.history_steps = c.sizes.t_h;
  TrackTable table(tc);
  table.begin_step();
  EXPECT_TRUE(table.observe(agent(1, 20.0f, 2.0f)));
  AgentObservation bad = agent(2, 25.0f, 2.0f);
  bad.x = std::nanf("");
  EXPECT_FALSE(table.observe(bad));
  table.end_step();
  EXPECT_EQ(table.counters().rejected_non_finite, 1u);
  const FrameStats s = b.build_frame(table, {}, c.sizes.n_max);
  EXPECT_EQ(s.agents, 1);
  for (const auto& t : b.tensors()) {
    if (t.is_int64) continue;
    const auto* v = static_cast<const float*>(t.data);
    for (size_t i = 0; i < t.elements; ++i) ASSERT_TRUE(std::isfinite(v[i])) << t.name << " " << i;
  }
  // A drop-out is masked, not invented: agent 1 unseen next step is no row.
  table.begin_step();
  table.observe(agent(3, 30.0f, 2.0f));
  table.end_step();
  table.begin_step();
  table.observe(agent(1, 19.5f, 2.0f));
  table.end_step();
  const FrameStats s2 = b.build_frame(table, {}, c.sizes.n_max);
  EXPECT_EQ(s2.agents, 1);  // agent 3 missed the newest step
  const size_t T = static_cast<size_t>(c.sizes.t_h);
  EXPECT_EQ(b.agent_mask()[T - 1], 1.0f);
  EXPECT_EQ(b.agent_mask()[T - 2], 0.0f);  // the step agent 1 missed
  EXPECT_EQ(b.agent_mask()[T - 3], 1.0f);
  EXPECT_EQ(b.agent_feat()[(T - 2) * 14], 0.0f);
  EXPECT_EQ(b.agent_feat()[(T - 1) * 14 + 11], 0.0f) << "no step distance across a gap";
}

TEST(SceneBuilderInput, HeadOnAnUnknownLanePointsAtTheCentre) {
  const ModelCard c = card();
  SceneBuilder b(c);
  std::vector<SignalHead> heads(2);
  heads[0] = {15.0f, 2.0f, 1, "east_in", 3};
  heads[1] = {0.0f, 15.0f, 1, "no_such_lane", 0};
  std::string error;
  ASSERT_TRUE(b.build_map(cross_map(), heads, &error)) << error;
  EXPECT_EQ(b.map_stats().heads_unknown_lane, 1);
  TrackTableConfig tc;
  tc.history_steps = c.sizes.t_h;
  TrackTable table(tc);
  table.begin_step();
  table.observe(agent(1, 20.0f, 2.0f));
  table.end_step();
  std::vector<HeadLight> lights(2);
  lights[0].color = {1, 3, 2};
  lights[0].remaining = {10.0f, 30.0f, 3.0f};
  lights[1].color = {3, 2, 1};
  lights[1].remaining = {5.0f, 3.0f, 50.0f};
  b.build_frame(table, lights, c.sizes.n_max);
  EXPECT_EQ(b.light_mask()[0], 1.0f);
  EXPECT_EQ(b.light_mask()[1], 1.0f);
  // Red now (-10), green after the red (10), yellow after red and green (40).
  EXPECT_FLOAT_EQ(b.light_time()[0], -10.0f);
  EXPECT_FLOAT_EQ(b.light_time()[1], 10.0f);
  EXPECT_FLOAT_EQ(b.light_time()[2], 40.0f);
  // Head 1 points from (0, 15) to the centre: heading -pi/2; the agent heads pi.
  const float* e = &b.light_edge()[6];
  const float rel = -1.5707964f - 3.14159f;
  EXPECT_NEAR(e[3], std::cos(rel), 1e-6);
  EXPECT_NEAR(e[4], std::sin(rel), 1e-6);
  // Head 0's lane runs towards -x: heading pi.
  EXPECT_NEAR(b.light_edge()[3], std::cos(3.1415927f - 3.14159f), 1e-6);
}

TEST(SceneBuilderInput, MoreAgentsThanRowsKeepsTheNearestAndCountsTheCut) {
  const ModelCard c = card();
  SceneBuilder b(c);
  std::string error;
  ASSERT_TRUE(b.build_map(cross_map(), {}, &error)) << error;
  TrackTableConfig tc;
  tc.history_steps = c.sizes.t_h;
  TrackTable table(tc);
  table.begin_step();
  // Ids descending with distance; ids 7 and 8 tie at 40 m (the lower id stays).
  const std::vector<std::pair<uint32_t, float>> agents = {
      {9, 10.0f}, {8, 40.0f}, {7, 40.0f}, {6, 20.0f}, {5, 50.0f}, {4, 5.0f}, {3, 60.0f}};
  for (const auto& [id, x] : agents) table.observe(agent(id, x, 0.0f));
  table.end_step();
  FrameStats s;
  uint64_t allocations = 0;
  {
    i2x::testing::CountAllocations scope;
    s = b.build_frame(table, {}, 4);
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(s.agents, 4);
  EXPECT_EQ(s.cut, 3);
  std::vector<uint32_t> ids;
  for (const int slot : b.row_slots()) ids.push_back(table.track_id(slot));
  EXPECT_EQ(ids, (std::vector<uint32_t>{4, 6, 7, 9}));
  // Rows past the kept agents are zero padding.
  const size_t T = static_cast<size_t>(c.sizes.t_h);
  for (size_t i = 4 * T; i < 8 * T; ++i) EXPECT_EQ(b.agent_mask()[i], 0.0f);
  // Fewer agents next frame: the old rows are cleared.
  table.begin_step();
  table.observe(agent(4, 5.0f, 0.0f));
  table.end_step();
  EXPECT_EQ(b.build_frame(table, {}, 4).agents, 1);
  for (size_t i = T; i < 4 * T; ++i) EXPECT_EQ(b.agent_mask()[i], 0.0f);
  EXPECT_EQ(b.agent_pose()[4], 0.0f);
}

TEST(SceneBuilderInput, MalformedMapAndCardAreClearErrors) {
  const fs::path dir = fs::temp_directory_path() / "i2x_scene_builder_test";
  fs::create_directories(dir);
  std::ofstream(dir / "bad_turn.json")
      << R"({"LANE": {"a": {"centerline": [[0,0],[1,0]], "turn_direction": "SIDEWAYS"}}})";
  std::ofstream(dir / "short.json") << R"({"LANE": {"a": {"centerline": [[0,0]]}}})";
  std::ofstream(dir / "card.json") << R"({"sizes": {"N_max": 4}, "constants": {}})";
  SceneMap m;
  std::string error;
  EXPECT_FALSE(load_map_json((dir / "bad_turn.json").string(), &m, &error));
  EXPECT_NE(error.find("turn_direction"), std::string::npos) << error;
  EXPECT_FALSE(load_map_json((dir / "short.json").string(), &m, &error));
  EXPECT_NE(error.find("lane a"), std::string::npos) << error;
  EXPECT_FALSE(load_map_json((dir / "missing.json").string(), &m, &error));
  ModelCard c;
  EXPECT_FALSE(load_model_card((dir / "card.json").string(), &c, &error));
  EXPECT_NE(error.find("T_h"), std::string::npos) << error;
}

// issue 18, defects 1 and 7: each of these aborted on an uncaught exception
// or loaded a map that moved predictions by tens of metres.
TEST(SceneBuilderInput, MapsOfTheWrongShapeOrWithImpossibleGeometryAreRefused) {
  const fs::path dir = fs::temp_directory_path() / "i2x_scene_builder_test";
  fs::create_directories(dir);
  const std::string lane =
      R"("LANE": {"a": {"centerline": [[0,0],[1,0]], "is_intersection": true}})";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[1,2,3]", "not a JSON object"},
      {"\"text\"", "not a JSON object"},
      {"{" + lane + R"(, "INTERSECTION": {"center": ["a", "b"]}})", "center"},
      {"{" + lane + R"(, "INTERSECTION": {"center": [1]}})", "center"},
      {"{" + lane + R"(, "INTERSECTION": {"center": [0, 0], "diameter": -5}})", "diameter"},
      {"{" + lane + R"(, "INTERSECTION": {"center": [0, 0], "diameter": 1e300}})", "diameter"},
      {"{" + lane + R"(, "INTERSECTION": {"center": [0, 0], "diameter": 0}})", "diameter"},
      {"{" + lane + R"(, "INTERSECTION": {"center": [0, 0], "diameter": "wide"}})", "diameter"},
      {"{" + lane + R"(, "INTERSECTION": [1, 2]})", "INTERSECTION"},
      {R"({"lanes": [{"lane_id": "a", "centerline": [[0,0],[1,0]]}], "center": ["x", 0]})",
       "center"},
      {R"({"LANE": {"a": {"centerline": [[0,0],[1,0]], "predecessors": 5}}, "x": 1})", ""},
  };
  int i = 0;
  for (const auto& [text, want] : cases) {
    const fs::path p = dir / ("shape_" + std::to_string(i++) + ".json");
    std::ofstream(p) << text;
    SceneMap m;
    std::string error;
    if (want.empty()) {
      EXPECT_TRUE(load_map_json(p.string(), &m, &error)) << text << ": " << error;
      continue;
    }
    EXPECT_FALSE(load_map_json(p.string(), &m, &error)) << text;
    EXPECT_NE(error.find(want), std::string::npos) << text << ": " << error;
    EXPECT_NE(error.find(p.string()), std::string::npos) << error;
  }
  // A sane diameter loads.
  const fs::path ok = dir / "shape_ok.json";
  std::ofstream(ok) << "{" + lane + R"(, "INTERSECTION": {"center": [1, 2], "diameter": 36.5}})";
  SceneMap m;
  std::string error;
  ASSERT_TRUE(load_map_json(ok.string(), &m, &error)) << error;
  EXPECT_EQ(m.diameter, 36.5);
  EXPECT_EQ(m.center[1], 2.0f);
}

// Map stage 4 with lane_topology_slots = 4 (PREPROCESSING.md): slots 0-3 are
// predecessor, successor, left, right; the nearest segments follow. Untrusted
// relations (an id the map lacks, a lane its own neighbour, a cut piece, a
// non-string id) are absent, never a crash; missing ids are counted.
TEST(SceneBuilderInput, LaneTopologySlotsFollowTheMapAndAbsentRelationsAreMasked) {
  const fs::path dir = fs::temp_directory_path() / "i2x_scene_builder_test";
  fs::create_directories(dir);
  const fs::path path = dir / "topology.json";
  std::ofstream(path) << R"({"LANE": {
    "a": {"centerline": [[0,0],[40,0]], "predecessors": [7], "successors": ["ghost", "b"],
          "l_neighbor_id": "c", "r_neighbor_id": "ghost"},
    "b": {"centerline": [[40,0],[50,0]], "predecessors": ["a"], "successors": 5,
          "l_neighbor_id": null},
    "c": {"centerline": [[0,3.5],[40,3.5]], "l_neighbor_id": "c", "r_neighbor_id": "a"}},
    "INTERSECTION": {"center": [50, 0], "diameter": 30}})";
  SceneMap m;
  std::string error;
  ASSERT_TRUE(load_map_json(path.string(), &m, &error)) << error;
  ModelCard c = card();
  c.sizes.lane_topology_slots = 4;
  ASSERT_GE(c.sizes.k_lane_lane, 5);
  const auto kl = static_cast<size_t>(c.sizes.k_lane_lane);
  // Per row: predecessor, successor, left, right (-1 = absent: index 0, mask 0).
  const auto expect = [&](const SceneBuilder& b, const std::vector<std::array<int, 4>>& want) {
    for (size_t r = 0; r < want.size(); ++r) {
      for (size_t slot = 0; slot < 4; ++slot) {
        SCOPED_TRACE("row " + std::to_string(r) + " slot " + std::to_string(slot));
        const int w = want[r][slot];
        EXPECT_EQ(b.lane_nbr_index()[r * kl + slot], w < 0 ? 0 : w);
        EXPECT_EQ(b.lane_nbr_mask()[r * kl + slot], w < 0 ? 0.0f : 1.0f);
        if (w < 0) {
          EXPECT_EQ(b.lane_nbr_edge()[(r * kl + slot) * 6], 0.0f);
        }
      }
    }
  };
  {
    // Rows: a0 a1 a2 (15 m pieces of 40 m), b0, c0 c1 c2.
    SceneBuilder b(c);
    ASSERT_TRUE(b.build_map(m, {}, &error)) << error;
    EXPECT_EQ(b.map_stats().relations_missing, 2);  // a's "ghost" successor and right neighbour
    expect(b, {{-1, 1, 4, -1},
               {0, 2, 5, -1},
               {1, 3, 6, -1},
               {2, -1, -1, -1},
               {-1, 5, -1, 0},
               {4, 6, -1, 1},
               {5, -1, -1, 2}});
    // The nearest segments follow the topology: a0's nearest is c0, 3.5 m away.
    EXPECT_EQ(b.lane_nbr_index()[4], 4);
    EXPECT_NEAR(b.lane_nbr_edge()[4 * 6], 0.35f, 1e-6);
  }
  {
    // Five segments kept (nearest the centre at x = 50): a0 and c0 are cut, so
    // a1 and c1 have no predecessor (a cut piece is not replaced by another).
    c.sizes.lanes_count = 5;
    SceneBuilder b(c);
    ASSERT_TRUE(b.build_map(m, {}, &error)) << error;
    EXPECT_EQ(b.map_stats().segments_cut, 2);
    expect(b, {{-1, 1, 3, -1}, {0, 2, 4, -1}, {1, -1, -1, -1}, {-1, 4, -1, 0}, {3, -1, -1, 1}});
  }
  {
    // Without topology slots (models before issue 16) slot 0 is the nearest.
    c.sizes.lanes_count = 512;
    c.sizes.lane_topology_slots = 0;
    SceneBuilder b(c);
    ASSERT_TRUE(b.build_map(m, {}, &error)) << error;
    EXPECT_EQ(b.lane_nbr_index()[0], 4);
    EXPECT_EQ(b.map_stats().relations_missing, 0);
  }
  // A card whose topology slot count is not 0 or 4 is refused.
  auto doc = nlohmann::json::parse(std::ifstream(kModel / "model_card.json"));
  doc["sizes"]["lane_topology_slots"] = 3;
  std::ofstream(dir / "card_topo.json") << doc.dump();
  ModelCard bad;
  EXPECT_FALSE(load_model_card((dir / "card_topo.json").string(), &bad, &error));
  EXPECT_NE(error.find("lane_topology_slots"), std::string::npos) << error;
}

}  // namespace
}  // namespace i2x::runtime
