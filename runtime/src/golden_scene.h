// Test support: the exporter's golden scenes (models/i2xtraj-rt/golden) fed
// the runtime's way, observation by observation into a TrackTable.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "i2x/runtime/scene_builder.h"
#include "i2x/testing/golden_tensors.h"

namespace i2x::runtime {

namespace fs = std::filesystem;
inline const fs::path kModel = fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt";

inline ModelCard card() {
  ModelCard c;
  std::string error;
  EXPECT_TRUE(load_model_card((kModel / "model_card.json").string(), &c, &error)) << error;
  return c;
}

template <typename T>
std::vector<T> scene_array(const fs::path& dir, const std::string& name, std::vector<int>* shape) {
  const auto manifest = nlohmann::json::parse(std::ifstream(dir / "scene_arrays.json"));
  for (const auto& e : manifest) {
    if (e["name"] != name) continue;
    size_t n = 1;
    shape->clear();
    for (const auto& d : e["shape"]) {
      shape->push_back(d.get<int>());
      n *= d.get<size_t>();
    }
    return testing::load_golden_tensor<T>(dir, "scene_arrays.json", name, n);
  }
  ADD_FAILURE() << "no scene array " << name;
  return {};
}

struct GoldenScene {
  SceneMap map;
  std::vector<SignalHead> heads;
  std::vector<HeadLight> lights;
  std::unique_ptr<TrackTable> table;
};

// The raw scene through the runtime's path up to its "now" step.
inline GoldenScene replay_scene(const fs::path& dir, const ModelCard& c) {
  GoldenScene g;
  const auto scene = nlohmann::json::parse(std::ifstream(dir / "scene.json"));
  const auto info = nlohmann::json::parse(std::ifstream(dir / "info.json"));
  std::string error;
  EXPECT_TRUE(load_map_json((dir / scene["map_file"].get<std::string>()).string(), &g.map, &error))
      << error;
  std::vector<int> s_ids, s_types, s_states, s_valid, s_lpos, s_ldir, s_lcol, s_lrem;
  const auto ids = scene_array<int64_t>(dir, "agent_ids", &s_ids);
  const auto types = scene_array<int64_t>(dir, "agent_types", &s_types);
  const auto states = scene_array<float>(dir, "states", &s_states);
  const auto valid = scene_array<float>(dir, "valid", &s_valid);
  const auto lpos = scene_array<float>(dir, "light_positions", &s_lpos);
  const auto ldir = scene_array<int64_t>(dir, "light_directions", &s_ldir);
  const auto lcol = scene_array<int64_t>(dir, "light_colors", &s_lcol);
  const auto lrem = scene_array<float>(dir, "light_remaining", &s_lrem);
  const int n = s_states[0], steps = s_states[1], dim = s_states[2];
  const int heads = s_lpos[0];
  const auto lane_ids = scene["light_lane_ids"];
  for (int l = 0; l < heads; ++l) {
    SignalHead h;
    h.x = lpos[static_cast<size_t>(l) * 2];
    h.y = lpos[static_cast<size_t>(l) * 2 + 1];
    h.direction = static_cast<int>(ldir[static_cast<size_t>(l)]);
    if (static_cast<size_t>(l) < lane_ids.size()) h.lane_id = lane_ids[static_cast<size_t>(l)];
    g.heads.push_back(h);
  }
  const int now = info["now_step"].get<int>();
  for (int l = 0; l < heads; ++l) {
    HeadLight light;
    for (int j = 0; j < 3; ++j) {
      const size_t at =
          (static_cast<size_t>(now) * static_cast<size_t>(heads) + static_cast<size_t>(l)) * 3 +
          static_cast<size_t>(j);
      light.color[static_cast<size_t>(j)] = static_cast<uint8_t>(lcol[at]);
      light.remaining[static_cast<size_t>(j)] = lrem[at];
    }
    g.lights.push_back(light);
  }
  TrackTableConfig tc;
  tc.capacity = c.sizes.n_max;
  tc.history_steps = c.sizes.t_h;
  tc.max_missing_steps = c.sizes.t_h - 1;
  tc.center = {g.map.center[0], g.map.center[1]};
  g.table = std::make_unique<TrackTable>(tc);
  EXPECT_LT(now, steps);
  for (int t = 0; t <= now; ++t) {
    g.table->begin_step();
    for (int a = 0; a < n; ++a) {
      if (valid[static_cast<size_t>(a) * static_cast<size_t>(steps) + static_cast<size_t>(t)] ==
          0.0f)
        continue;
      const float* st =
          &states[(static_cast<size_t>(a) * static_cast<size_t>(steps) + static_cast<size_t>(t)) *
                  static_cast<size_t>(dim)];
      AgentObservation o;
      o.id = static_cast<uint32_t>(ids[static_cast<size_t>(a)]);
      o.type = static_cast<AgentType>(types[static_cast<size_t>(a)] + 1);
      o.x = st[0];
      o.y = st[1];
      o.theta = st[2];
      o.v_x = st[3];
      o.v_y = st[4];
      o.length = st[5];
      o.width = st[6];
      EXPECT_TRUE(g.table->observe(o));
    }
    g.table->end_step();
  }
  return g;
}

inline std::vector<fs::path> golden_scenes() {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(kModel / "golden")) {
    if (e.is_directory()) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace i2x::runtime
