// This core's float matrix-multiply ceiling: the yardstick the cycle benchmark
// reports its achieved GFLOP/s against. Square single-threaded Eigen GEMMs at
// the sizes the model's matmuls have (hidden 64: [N*k, 64] x [64, 64]) and
// larger ones that reach the peak.
#include <benchmark/benchmark.h>

#include <Eigen/Core>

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

}  // namespace

BENCHMARK(BM_SgemmEigen)
    ->Args({4096, 64, 64})   // one agent-edge MLP layer at N = 256, k = 16
    ->Args({16384, 64, 64})  // the same over K = 6 modes (rounded)
    ->Args({256, 256, 256})
    ->Args({512, 512, 512})
    ->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
