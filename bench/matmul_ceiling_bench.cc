// This core's float matrix-multiply ceiling: the yardstick the cycle benchmark
// reports its achieved GFLOP/s against (bench/peers.py takes the best GEMM
// rate of this run). Single-threaded GEMMs, Eigen's and the model's own
// kernel, at the sizes the model's matmuls have (hidden 64: [N*k, 64] x
// [64, 64]) and larger ones, and the core's multiply-add peak with every
// operand in registers, which no GEMM reaches.
#include <benchmark/benchmark.h>

#include <Eigen/Core>

#include "i2x/kernels/f32_gemm.h"
#include "i2x/kernels/matmul.h"
#include "i2x/kernels/simd.h"

namespace {

using Matrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

void BM_SgemmEigen(benchmark::State& state) {
  const Eigen::Index m = state.range(0), k = state.range(1), n = state.range(2);
  Matrix a = Matrix::Random(m, k), b = Matrix::Random(k, n), c(m, n);
  for (auto _ : state) {
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * static_cast<double>(m * k * n),
                                                 benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
}

// The model's own path: i2x::kernels::f32_gemm, the direct register-tiled
// kernel matmul() runs for these shapes (no packing), with a per-column bias.
void BM_F32GemmDirect(benchmark::State& state) {
  const Eigen::Index m = state.range(0), k = state.range(1), n = state.range(2);
  Matrix a = Matrix::Random(m, k), b = Matrix::Random(k, n), c(m, n);
  Eigen::VectorXf bias = Eigen::VectorXf::Random(n);
  i2x::kernels::MatMulEpilogue e;
  e.bias = bias.data();
  e.column_stride = 1;
  for (auto _ : state) {
    i2x::kernels::f32_gemm(m, n, k, a.data(), k, b.data(), n, c.data(), n, 1.0f, e);
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * static_cast<double>(m * k * n),
                                                 benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
}

// Independent multiply-add chains on vectors in registers: enough of them to
// cover the FMA latency on every pipe (2 pipes x 4 cycles x 1.5).
void BM_FmaPeak(benchmark::State& state) {
  using i2x::kernels::simd::F32Vec;
  using i2x::kernels::simd::splat;
  constexpr int kChains = 12;
  constexpr int kSteps = 1024;
  F32Vec acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = splat(0.5f + 0.01f * static_cast<float>(i));
  F32Vec x = splat(0.999f), y = splat(0.001f);
  for (auto _ : state) {
    benchmark::DoNotOptimize(x);
    benchmark::DoNotOptimize(y);
    for (int s = 0; s < kSteps; ++s) {
      for (F32Vec& a : acc) a = a * x + y;
    }
    for (F32Vec& a : acc) benchmark::DoNotOptimize(a);
  }
  state.counters["GFLOP/s"] = benchmark::Counter(
      2.0 * kChains * kSteps * i2x::kernels::simd::kF32Lanes,
      benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
}

}  // namespace

BENCHMARK(BM_FmaPeak)->Unit(benchmark::kMicrosecond);

BENCHMARK(BM_F32GemmDirect)
    ->Args({1536, 64, 64})   // a batch of 256 [6, 64] x [64, 64], folded into one product
    ->Args({4096, 64, 64})   // one agent-edge MLP layer at N = 256, k = 16
    ->Args({16384, 64, 64})  // the same over K = 6 modes (rounded)
    ->Args({1536, 128, 100})
    ->Unit(benchmark::kMicrosecond);

BENCHMARK(BM_SgemmEigen)
    ->Args({1536, 64, 64})
    ->Args({4096, 64, 64})   // one agent-edge MLP layer at N = 256, k = 16
    ->Args({16384, 64, 64})  // the same over K = 6 modes (rounded)
    ->Args({256, 256, 256})
    ->Args({512, 512, 512})
    ->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
