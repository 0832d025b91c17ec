// One cycle of the generated I2XTraj-RT float model (N_max = 256, K = 6,
// T_f = 50), single thread, on a golden scene's inputs. The graph's shapes are
// static, so the cost does not depend on how many agents are present.
// bench/peers.py runs this beside ONNX Runtime and PyTorch on the same ONNX
// file and inputs and prints the ratios.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <vector>

#include "i2x/testing/golden_tensors.h"
#include "i2xtraj_rt.h"

namespace {

using Model = i2x::models::I2xTrajRt;
namespace fs = std::filesystem;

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

void BM_I2xTrajRtFloat_Run(benchmark::State& state) {
  // On a board the source tree is not there: scripts/board-bench.sh ships the scene.
  const char* scene = std::getenv("I2X_GOLDEN_SCENE");
  const Scene s(scene ? fs::path(scene)
                      : fs::path(I2X_SOURCE_DIR) / "models/i2xtraj-rt/golden/scene_00");
  auto model = std::make_unique<Model>();
  model->init({s.lane_attr.data(), s.lane_nbr_index.data(), s.lane_nbr_edge.data(),
               s.lane_nbr_mask.data(), s.light_dir.data(), s.mode_bounds.data()});
  std::vector<float> traj_map(Model::k_traj_map_elements), traj_local(Model::k_traj_local_elements),
      agent_probs(Model::k_agent_probs_elements), scene_probs(Model::k_scene_probs_elements);
  std::vector<int64_t> mode_order(Model::k_mode_order_elements);
  const Model::Inputs in{s.agent_feat.data(),      s.agent_mask.data(),     s.hist_edge.data(),
                         s.agent_nbr_index.data(), s.agent_nbr_edge.data(), s.agent_nbr_mask.data(),
                         s.lane_index.data(),      s.lane_edge.data(),      s.lane_edge_mask.data(),
                         s.light_edge.data(),      s.light_time.data(),     s.light_mask.data(),
                         s.agent_pose.data()};
  const Model::Outputs out{traj_map.data(), traj_local.data(), agent_probs.data(),
                           scene_probs.data(), mode_order.data()};
  for (auto _ : state) {
    model->run(in, out);
    benchmark::DoNotOptimize(traj_map.data());
    benchmark::ClobberMemory();
  }
  state.counters["N"] = static_cast<double>(Model::kN_max);
  state.counters["arena_MB"] = static_cast<double>(Model::kArenaBytes) / 1e6;
}

}  // namespace

BENCHMARK(BM_I2xTrajRtFloat_Run)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
