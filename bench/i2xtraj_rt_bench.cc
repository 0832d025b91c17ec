// One cycle of the generated I2XTraj-RT float model (and the fixed-point one) at every size the
// board profile builds (N = 16, 64, 128 and 256 agents on the host profiles; K = 6, T_f = 50),
// single thread, on a golden scene's inputs; all sizes come from the one ONNX file (i2x-codegen
// --dim N_max=...) and share one weights blob. The graph's shapes are static, so the cost depends
// on N, not on how many agents are present. Counters: the memory report (arena, weights, the
// planner's peak-live lower bound, the deepest stack of run()). bench/peers.py runs this beside
// ONNX Runtime and PyTorch on the same ONNX graphs and inputs and prints the ratios.
//
// Two scenes: the sparse golden scene_01 (8 agents at every size; the names without a suffix,
// comparable with earlier results) and the dense one of bench/dense_scene.py (as many agents as
// the size holds; the names with "Dense", registered where the build made the scenes: target
// bench_dense_scenes). The float kernels do the same work for a padding row as for an agent; the
// integer GATv2 skips a padding query's keys, so only the dense case is what a busy junction costs.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "i2xtraj_rt_sizes.h"
#include "i2xtraj_scene.h"
#if I2X_BENCH_FIXED
#include "i2xtraj_rt_fixed_sizes.h"
#endif

namespace {

namespace fs = std::filesystem;

template <class Model>
void BM_I2xTrajRt_Run(benchmark::State& state, const fs::path& scene) {
  i2x::bench::Runner<Model> r(scene);
  const size_t baseline = i2x::bench::peak_stack_bytes([] {});
  const size_t stack = i2x::bench::peak_stack_bytes([&r] { r.run(); });
  for (auto _ : state) {
    r.run();
    benchmark::DoNotOptimize(r.result.traj_map.data());
    benchmark::ClobberMemory();
  }
  state.counters["N"] = static_cast<double>(Model::kN_max);
  state.counters["agents"] = static_cast<double>(r.scene.agents);
  state.counters["arena_MB"] = static_cast<double>(Model::kArenaBytes) / 1e6;
  state.counters["persistent_MB"] = static_cast<double>(Model::kPersistentBytes) / 1e6;
  state.counters["scratch_MB"] = static_cast<double>(Model::kScratchBytes) / 1e6;
  state.counters["peak_live_MB"] = static_cast<double>(Model::kPeakLiveBytes) / 1e6;
  state.counters["weights_MB"] = static_cast<double>(Model::kWeightBytes) / 1e6;
  state.counters["stack_KB"] = static_cast<double>(stack - baseline) / 1e3;
}

// The whole graph every cycle, map encoder included: the work ONNX Runtime
// and PyTorch do per call, which run() alone skips (init() did it once).
template <class Model>
void BM_I2xTrajRt_InitAndRun(benchmark::State& state, const fs::path& scene) {
  i2x::bench::Runner<Model> r(scene);
  for (auto _ : state) {
    r.init();
    r.run();
    benchmark::DoNotOptimize(r.result.traj_map.data());
    benchmark::ClobberMemory();
  }
  state.counters["N"] = static_cast<double>(Model::kN_max);
  state.counters["agents"] = static_cast<double>(r.scene.agents);
}

// Both benchmarks for every size, named BM_..._Run<I2xTrajRtN{N}> (bench/peers.py filters by it);
// the fixed-point model's as BM_I2xTrajRtFixed_Run<I2xTrajRtFixedN{N}> (the same body: the
// same API, float inputs quantized inside run()); on the dense scene BM_..._RunDense<...>.
template <bool kFixed>
struct Names {
  static constexpr const char* kRun = kFixed ? "BM_I2xTrajRtFixed_Run" : "BM_I2xTrajRtFloat_Run";
  static constexpr const char* kInitAndRun =
      kFixed ? "BM_I2xTrajRtFixed_InitAndRun" : "BM_I2xTrajRtFloat_InitAndRun";
  static constexpr const char* kClass = kFixed ? "<I2xTrajRtFixedN" : "<I2xTrajRtN";
};

template <bool kFixed>
struct RegisterAt {
  template <class... Models>
  struct RegisterSizes {
    RegisterSizes() { (add<Models>(), ...); }
    template <class Model>
    static void add() {
      using N = Names<kFixed>;
      const std::string size = N::kClass + std::to_string(Model::kN_max) + ">";
      add_scene<Model>("", size, i2x::bench::default_scene());
      if (const fs::path dense = i2x::bench::dense_scene(Model::kN_max); !dense.empty()) {
        add_scene<Model>("Dense", size, dense);
      } else if (!kFixed) {
        std::fprintf(stderr, "no dense scene for N = %lld (build the target bench_dense_scenes)\n",
                     static_cast<long long>(Model::kN_max));
      }
    }
    template <class Model>
    static void add_scene(const std::string& suffix, const std::string& size, const fs::path& dir) {
      using N = Names<kFixed>;
      benchmark::RegisterBenchmark((N::kRun + suffix + size).c_str(),
                                   [dir](benchmark::State& s) { BM_I2xTrajRt_Run<Model>(s, dir); })
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
      benchmark::RegisterBenchmark(
          (N::kInitAndRun + suffix + size).c_str(),
          [dir](benchmark::State& s) { BM_I2xTrajRt_InitAndRun<Model>(s, dir); })
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
    }
  };
};

const i2x::models::WithI2xTrajRtSizes<RegisterAt<false>::RegisterSizes> registered;
#if I2X_BENCH_FIXED
const i2x::models::WithI2xTrajRtFixedSizes<RegisterAt<true>::RegisterSizes> registered_fixed;
#endif

}  // namespace

BENCHMARK_MAIN();
