// A golden scene's inputs for any generated size of I2XTraj-RT (the agent
// tensors are stored with the present agents only and zero-padded to the
// model's N), and a runner that owns the model and its output buffers.
#pragma once

#include <pthread.h>
#include <sys/mman.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "i2x/testing/golden_tensors.h"

namespace i2x::bench {

namespace fs = std::filesystem;

// scene_01 has fewer than 16 agents: every size from 16 up holds all of them, so every
// size runs the same scene. On a board the source tree is not there:
// scripts/board-bench.sh ships the scene and names it in I2X_GOLDEN_SCENE.
inline fs::path default_scene() {
  if (const char* shipped = std::getenv("I2X_GOLDEN_SCENE")) return fs::path(shipped);
  return fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden/scene_01";
}

template <class Model>
struct Scene {
  std::vector<float> lane_attr, lane_nbr_edge, lane_nbr_mask, light_dir, mode_bounds;
  std::vector<int64_t> lane_nbr_index, agent_nbr_index, lane_index;
  std::vector<float> agent_feat, agent_mask, hist_edge, agent_nbr_edge, agent_nbr_mask, lane_edge,
      lane_edge_mask, light_edge, light_time, light_mask, agent_pose;

  explicit Scene(const fs::path& d) {
    using i2x::testing::load_golden_tensor;
    const std::string in = "inputs.json";
    lane_attr = load_golden_tensor<float>(d, in, "lane_attr", Model::k_lane_attr_elements);
    lane_nbr_index =
        load_golden_tensor<int64_t>(d, in, "lane_nbr_index", Model::k_lane_nbr_index_elements);
    lane_nbr_edge =
        load_golden_tensor<float>(d, in, "lane_nbr_edge", Model::k_lane_nbr_edge_elements);
    lane_nbr_mask =
        load_golden_tensor<float>(d, in, "lane_nbr_mask", Model::k_lane_nbr_mask_elements);
    light_dir = load_golden_tensor<float>(d, in, "light_dir", Model::k_light_dir_elements);
    mode_bounds = load_golden_tensor<float>(d, in, "mode_bounds", Model::k_mode_bounds_elements);
    agent_feat = load_golden_tensor<float>(d, in, "agent_feat", Model::k_agent_feat_elements);
    agent_mask = load_golden_tensor<float>(d, in, "agent_mask", Model::k_agent_mask_elements);
    hist_edge = load_golden_tensor<float>(d, in, "hist_edge", Model::k_hist_edge_elements);
    agent_nbr_index =
        load_golden_tensor<int64_t>(d, in, "agent_nbr_index", Model::k_agent_nbr_index_elements);
    agent_nbr_edge =
        load_golden_tensor<float>(d, in, "agent_nbr_edge", Model::k_agent_nbr_edge_elements);
    agent_nbr_mask =
        load_golden_tensor<float>(d, in, "agent_nbr_mask", Model::k_agent_nbr_mask_elements);
    lane_index = load_golden_tensor<int64_t>(d, in, "lane_index", Model::k_lane_index_elements);
    lane_edge = load_golden_tensor<float>(d, in, "lane_edge", Model::k_lane_edge_elements);
    lane_edge_mask =
        load_golden_tensor<float>(d, in, "lane_edge_mask", Model::k_lane_edge_mask_elements);
    light_edge = load_golden_tensor<float>(d, in, "light_edge", Model::k_light_edge_elements);
    light_time = load_golden_tensor<float>(d, in, "light_time", Model::k_light_time_elements);
    light_mask = load_golden_tensor<float>(d, in, "light_mask", Model::k_light_mask_elements);
    agent_pose = load_golden_tensor<float>(d, in, "agent_pose", Model::k_agent_pose_elements);
  }
};

template <class Model>
struct Runner {
  Scene<Model> scene;
  std::unique_ptr<Model> model = std::make_unique<Model>();
  // The model's scratch workspace (the runtime shares one among all sizes).
  std::unique_ptr<typename Model::Workspace> scratch =
      std::make_unique<typename Model::Workspace>();
  std::vector<float> traj_map, traj_local, agent_probs, scene_probs;
  std::vector<int64_t> mode_order;
  typename Model::Inputs in;
  typename Model::Outputs out;

  explicit Runner(const fs::path& dir = default_scene())
      : scene(dir),
        traj_map(Model::k_traj_map_elements),
        traj_local(Model::k_traj_local_elements),
        agent_probs(Model::k_agent_probs_elements),
        scene_probs(Model::k_scene_probs_elements),
        mode_order(Model::k_mode_order_elements) {
    init();
    const Scene<Model>& s = scene;
    in = {.agent_feat = s.agent_feat.data(),
          .agent_mask = s.agent_mask.data(),
          .hist_edge = s.hist_edge.data(),
          .agent_nbr_index = s.agent_nbr_index.data(),
          .agent_nbr_edge = s.agent_nbr_edge.data(),
          .agent_nbr_mask = s.agent_nbr_mask.data(),
          .lane_index = s.lane_index.data(),
          .lane_edge = s.lane_edge.data(),
          .lane_edge_mask = s.lane_edge_mask.data(),
          .light_edge = s.light_edge.data(),
          .light_time = s.light_time.data(),
          .light_mask = s.light_mask.data(),
          .agent_pose = s.agent_pose.data()};
    out = {.traj_map = traj_map.data(),
           .traj_local = traj_local.data(),
           .agent_probs = agent_probs.data(),
           .scene_probs = scene_probs.data(),
           .mode_order = mode_order.data()};
  }
  // The map's part of the graph (static inputs), which the runtime runs once per intersection.
  void init() {
    const Scene<Model>& s = scene;
    model->init({.lane_attr = s.lane_attr.data(),
                 .lane_nbr_index = s.lane_nbr_index.data(),
                 .lane_nbr_edge = s.lane_nbr_edge.data(),
                 .lane_nbr_mask = s.lane_nbr_mask.data(),
                 .light_dir = s.light_dir.data(),
                 .mode_bounds = s.mode_bounds.data()},
                scratch->bytes);
  }
  void run() { model->run(in, out, scratch->bytes); }
};

// The deepest stack one call of fn() uses: fn runs on a thread whose stack
// is painted with a pattern, and the untouched part is counted afterwards.
template <class Fn>
size_t peak_stack_bytes(Fn fn) {
  constexpr size_t kStack = 1 << 20;
  constexpr unsigned char kPaint = 0xA5;
  void* stack = mmap(nullptr, kStack, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (stack == MAP_FAILED) throw std::runtime_error("mmap failed");
  std::memset(stack, kPaint, kStack);
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_attr_setstack(&attr, stack, kStack);
  pthread_t thread;
  auto body = [](void* p) -> void* {
    (*static_cast<Fn*>(p))();
    return nullptr;
  };
  if (pthread_create(&thread, &attr, body, &fn) != 0) throw std::runtime_error("pthread_create");
  pthread_join(thread, nullptr);
  pthread_attr_destroy(&attr);
  // The stack grows down: the painted bytes left at the low end were never used.
  const auto* bytes = static_cast<const unsigned char*>(stack);
  size_t untouched = 0;
  while (untouched < kStack && bytes[untouched] == kPaint) ++untouched;
  munmap(stack, kStack);
  return kStack - untouched;
}

}  // namespace i2x::bench
