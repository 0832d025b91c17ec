// The int8 GEMM ceiling: q_gemm_simd (the variant this build's ISA flags
// choose, see q_gemm_simd.h) at the fixed-point model's GEMM shapes, int8 and
// int16 activations, with the model's epilogue (per-column bias and
// requantization), single thread; and the scalar reference q_gemm beside it.
// bench/peers.py takes the best rate as the ceiling (GOP/s, 2 * M * N * K per
// GEMM) and the model's GEMM work against it.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>
#include <vector>

#include "i2x/kernels/q_gemm.h"
#include "i2x/kernels/q_gemm_packed.h"
#include "i2x/kernels/q_gemm_simd.h"

namespace {

template <class TA, bool kSimd>
void BM_QGemm(benchmark::State& state) {
  const int64_t m = state.range(0), n = state.range(1), k = state.range(2);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> av(-i2x::kernels::kQMax<TA>, i2x::kernels::kQMax<TA>);
  std::uniform_int_distribution<int> wv(-127, 127);
  std::vector<TA> a(static_cast<size_t>(m * k));
  for (TA& x : a) x = static_cast<TA>(av(rng));
  std::vector<int8_t> b(static_cast<size_t>(k * n));
  for (int8_t& x : b) x = static_cast<int8_t>(wv(rng));
  std::vector<int8_t> packed(static_cast<size_t>(i2x::kernels::q_gemm_packed_size(k, n)));
  i2x::kernels::q_gemm_pack_b(k, n, b.data(), n, packed.data());
  std::vector<int32_t> bias(static_cast<size_t>(n), 1000);
  std::vector<i2x::kernels::QuantizedMultiplier> requant(
      static_cast<size_t>(n), i2x::kernels::quantize_multiplier(1.0 / 3000.0));
  i2x::kernels::QGemmEpilogue e;
  e.bias = bias.data();
  e.requant = requant.data();
  std::vector<int8_t> c(static_cast<size_t>(m * n));
  for (auto _ : state) {
    if constexpr (kSimd) {
      i2x::kernels::q_gemm_simd<TA, int8_t>(m, n, k, a.data(), k, packed.data(), c.data(), n, e);
    } else {
      i2x::kernels::q_gemm<TA, int8_t>(m, n, k, a.data(), k, b.data(), n, c.data(), n, e);
    }
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  const double ops = 2.0 * static_cast<double>(m * n * k);
  state.counters["GOPS"] = benchmark::Counter(ops, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["GOPS"].value /= 1e9;
  state.SetLabel(kSimd ? i2x::kernels::q_gemm_simd_variant<TA>() : "q_gemm (scalar reference)");
}

// The model's GEMM shapes at N = 256 (M = rows, N = 64 columns, K = 64 mostly).
void Shapes(benchmark::internal::Benchmark* b) {
  for (const auto& s : std::vector<std::vector<int64_t>>{{1536, 64, 64},
                                                         {4096, 64, 64},
                                                         {5120, 64, 64},
                                                         {512, 64, 64},
                                                         {4096, 64, 6},
                                                         {1536, 128, 64},
                                                         {1536, 100, 128}}) {
    b->Args(s);
  }
  b->ArgNames({"M", "N", "K"});
}

BENCHMARK(BM_QGemm<int8_t, true>)->Apply(Shapes)->Name("BM_QGemmSimd_s8");
BENCHMARK(BM_QGemm<int16_t, true>)->Apply(Shapes)->Name("BM_QGemmSimd_s16");
BENCHMARK(BM_QGemm<int8_t, false>)->Apply(Shapes)->Name("BM_QGemmRef_s8");
BENCHMARK(BM_QGemm<int16_t, false>)->Apply(Shapes)->Name("BM_QGemmRef_s16");

}  // namespace

BENCHMARK_MAIN();
