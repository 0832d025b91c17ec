// One cycle of the generated I2XTraj-RT float model at N = 16, 64, 128 and
// 256 agents (K = 6, T_f = 50), single thread, on a golden scene's inputs; all
// four sizes come from the one ONNX file (i2x-codegen --dim N_max=...) and
// share one weights blob. The graph's shapes are static, so the cost depends
// on N, not on how many agents are present. Counters: the memory report
// (arena, weights, the planner's peak-live lower bound, the deepest stack of
// run()). bench/peers.py runs this beside ONNX Runtime and PyTorch on the
// same ONNX graphs and inputs and prints the ratios.
#include <benchmark/benchmark.h>

#include "i2xtraj_rt.h"
#include "i2xtraj_rt_n128.h"
#include "i2xtraj_rt_n16.h"
#include "i2xtraj_rt_n64.h"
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

using i2x::models::I2xTrajRtN128;
using i2x::models::I2xTrajRtN16;
using i2x::models::I2xTrajRtN64;
using I2xTrajRtN256 = i2x::models::I2xTrajRt;  // the card's own size

}  // namespace

BENCHMARK_TEMPLATE(BM_I2xTrajRtFloat_Run, I2xTrajRtN16)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_TEMPLATE(BM_I2xTrajRtFloat_Run, I2xTrajRtN64)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_TEMPLATE(BM_I2xTrajRtFloat_Run, I2xTrajRtN128)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_TEMPLATE(BM_I2xTrajRtFloat_Run, I2xTrajRtN256)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

BENCHMARK_TEMPLATE(BM_I2xTrajRtFloat_InitAndRun, I2xTrajRtN16)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_TEMPLATE(BM_I2xTrajRtFloat_InitAndRun, I2xTrajRtN64)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_TEMPLATE(BM_I2xTrajRtFloat_InitAndRun, I2xTrajRtN128)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_TEMPLATE(BM_I2xTrajRtFloat_InitAndRun, I2xTrajRtN256)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_MAIN();
