// One cycle of the generated I2XTraj-RT float model (and the fixed-point one) at every size the
// board profile builds (N = 16, 64, 128 and 256 agents on the host profiles; K = 6, T_f = 50),
// single thread, on a golden scene's inputs; all sizes come from the one ONNX file (i2x-codegen
// --dim N_max=...) and share one weights blob. The graph's shapes are static, so the cost depends
// on N, not on how many agents are present. Counters: the memory report (arena, weights, the
// planner's peak-live lower bound, the deepest stack of run()). bench/peers.py runs this beside
// ONNX Runtime and PyTorch on the same ONNX graphs and inputs and prints the ratios.
#include <benchmark/benchmark.h>

#include <string>

#include "i2xtraj_rt_sizes.h"
#include "i2xtraj_scene.h"
#if I2X_BENCH_FIXED
#include "i2xtraj_rt_fixed_sizes.h"
#endif

namespace {

template <class Model>
void BM_I2xTrajRt_Run(benchmark::State& state) {
  i2x::bench::Runner<Model> r;
  const size_t baseline = i2x::bench::peak_stack_bytes([] {});
  const size_t stack = i2x::bench::peak_stack_bytes([&r] { r.run(); });
  for (auto _ : state) {
    r.run();
    benchmark::DoNotOptimize(r.result.traj_map.data());
    benchmark::ClobberMemory();
  }
  state.counters["N"] = static_cast<double>(Model::kN_max);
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
void BM_I2xTrajRt_InitAndRun(benchmark::State& state) {
  i2x::bench::Runner<Model> r;
  for (auto _ : state) {
    r.init();
    r.run();
    benchmark::DoNotOptimize(r.result.traj_map.data());
    benchmark::ClobberMemory();
  }
  state.counters["N"] = static_cast<double>(Model::kN_max);
}

// Both benchmarks for every size, named BM_..._Run<I2xTrajRtN{N}> (bench/peers.py filters by it);
// the fixed-point model's as BM_I2xTrajRtFixed_Run<I2xTrajRtFixedN{N}> (the same body: the
// same API, float inputs quantized inside run()).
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
      benchmark::RegisterBenchmark((N::kRun + size).c_str(), BM_I2xTrajRt_Run<Model>)
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
      benchmark::RegisterBenchmark((N::kInitAndRun + size).c_str(), BM_I2xTrajRt_InitAndRun<Model>)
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
