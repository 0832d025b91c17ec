// Where one cycle of the generated model (N = 256) spends its time, per
// kernel call and per operator, from the generated code's timing hook
// (thread CPU time, so other processes on a shared machine do not count).
//
//   i2xtraj_rt_profile [RUNS] [--json FILE] [--scene sparse|dense|DIR]
//
// --scene: the sparse golden scene_01 (8 agents; the default, comparable with earlier profiles),
// the dense one of bench/dense_scene.py (target bench_dense_scenes; as many agents as N holds),
// or a folder in the golden-file layout.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#if I2X_PROFILE_FIXED  // i2xtraj_rt_fixed_profile: the fixed-point model's source
#include "i2xtraj_rt_fixed.h"
#else
#include "i2xtraj_rt.h"
#endif
#include "i2xtraj_scene.h"
#include "op_profile.h"

int main(int argc, char** argv) {
#if I2X_PROFILE_FIXED
  using Model = i2x::models::I2xTrajRtFixed;
#else
  using Model = i2x::models::I2xTrajRt;
#endif
  int runs = 20;
  std::string json_path;
  std::string scene_arg = "sparse";
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--json") == 0 && i + 1 < argc) {
      json_path = argv[++i];
    } else if (std::strcmp(argv[i], "--scene") == 0 && i + 1 < argc) {
      scene_arg = argv[++i];
    } else {
      runs = std::atoi(argv[i]);
    }
  }
  std::filesystem::path scene = scene_arg == "sparse"  ? i2x::bench::default_scene()
                                : scene_arg == "dense" ? i2x::bench::dense_scene(Model::kN_max)
                                                       : std::filesystem::path(scene_arg);
  if (scene.empty() || !std::filesystem::exists(scene / "inputs.json")) {
    std::fprintf(stderr, "no scene '%s' (the dense one: build the target bench_dense_scenes)\n",
                 scene_arg.c_str());
    return 2;
  }
  i2x::bench::Runner<Model> r(scene);
  for (int i = 0; i < 3; ++i) r.run();
  for (auto& t : i2x::bench::g_op_times) t = {};
  for (int i = 0; i < runs; ++i) r.run();

  std::vector<i2x::bench::OpTime> calls;
  std::map<std::string, std::pair<double, int>> by_op;
  double total = 0;
  for (const auto& t : i2x::bench::g_op_times) {
    if (t.calls == 0) continue;
    calls.push_back(t);
    const double ms = static_cast<double>(t.ns) / 1e6 / runs;
    by_op[t.op].first += ms;
    by_op[t.op].second += 1;
    total += ms;
  }
  std::sort(calls.begin(), calls.end(), [](const auto& a, const auto& b) { return a.ns > b.ns; });
  std::vector<std::pair<std::string, std::pair<double, int>>> ops(by_op.begin(), by_op.end());
  std::sort(ops.begin(), ops.end(),
            [](const auto& a, const auto& b) { return a.second.first > b.second.first; });
  std::printf(
      "I2XTraj-RT generated, N = %lld, %d runs: %.2f ms CPU per cycle in %zu kernel calls\n"
      "scene: %s (%d agents)\n",
      static_cast<long long>(Model::kN_max), runs, total, calls.size(), scene.string().c_str(),
      r.scene.agents);
  std::printf("memory: arena %.2f MB (planner lower bound %.2f MB), weights %.2f MB\n",
              Model::kArenaBytes / 1e6, Model::kPeakLiveBytes / 1e6, Model::kWeightBytes / 1e6);
  std::printf("\nper operator:\n");
  nlohmann::json report;
  report["N"] = Model::kN_max;
  report["cycle_cpu_ms"] = total;
  report["scene"] = scene.string();
  report["agents"] = r.scene.agents;
  for (const auto& [op, v] : ops) {
    std::printf("  %-22s %8.3f ms  %5.1f %%  (%d calls)\n", op.c_str(), v.first,
                100 * v.first / total, v.second);
    report["ops"].push_back({{"op", op}, {"ms", v.first}, {"calls", v.second}});
  }
  std::printf("\nslowest kernel calls:\n");
  for (size_t i = 0; i < calls.size(); ++i) {
    const double ms = static_cast<double>(calls[i].ns) / 1e6 / runs;
    if (i < 20) std::printf("  %8.3f ms  %-12s %s\n", ms, calls[i].op, calls[i].name);
    report["calls"].push_back({{"name", calls[i].name}, {"op", calls[i].op}, {"ms", ms}});
  }
  if (!json_path.empty()) std::ofstream(json_path) << report.dump(1) << "\n";
  return 0;
}
