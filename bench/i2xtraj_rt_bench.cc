// One cycle of the generated I2XTraj-RT float model at every size the board
// profile builds (N = 16, 64, 128 and 256 agents on the host profiles; K = 6,
// T_f = 50), single thread, on a golden scene's inputs; all sizes come from
// the one ONNX file (i2x-codegen --dim N_max=...) and share one weights blob. The graph's shapes
// are static, so the cost depends on N, not on how many agents are present. Counters: the memory
// report (arena, weights, the planner's peak-live lower bound, the deepest stack of run()).
// bench/peers.py runs this beside ONNX Runtime and PyTorch on the same ONNX graphs and inputs and
// prints the ratios.
#include <benchmark/benchmark.h>

#include <string>

#include "i2xtraj_rt_sizes.h"
#include "i2xtraj_scene.h"

namespace {

template <class Model>
void BM_I2xTrajRtFloat_Run(benchmark::State& state) {
  i2x::bench::Runner<Model> r;
  const size_t baseline = i2x::bench::peak_stack_bytes([] {});
  const size_t stack = i2x::bench::peak_stack_bytes([&r] { r.run(); });
  for (auto _ : state) {
    r.run();
    benchmark::DoNotOptimize(r.traj_map.data());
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
void BM_I2xTrajRtFloat_InitAndRun(benchmark::State& state) {
  i2x::bench::Runner<Model> r;
  for (auto _ : state) {
    r.init();
    r.run();
    benchmark::DoNotOptimize(r.traj_map.data());
    benchmark::ClobberMemory();
  }
  state.counters["N"] = static_cast<double>(Model::kN_max);
}

// Both benchmarks for every size, named BM_..._Run<I2xTrajRtN{N}> (bench/peers.py filters by it).
template <class... Models>
struct RegisterSizes {
  RegisterSizes() { (add<Models>(), ...); }
  template <class Model>
  static void add() {
    const std::string size = "<I2xTrajRtN" + std::to_string(Model::kN_max) + ">";
    benchmark::RegisterBenchmark(("BM_I2xTrajRtFloat_Run" + size).c_str(),
                                 BM_I2xTrajRtFloat_Run<Model>)
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
    benchmark::RegisterBenchmark(("BM_I2xTrajRtFloat_InitAndRun" + size).c_str(),
                                 BM_I2xTrajRtFloat_InitAndRun<Model>)
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  }
};

const i2x::models::WithI2xTrajRtSizes<RegisterSizes> registered;

}  // namespace

BENCHMARK_MAIN();
