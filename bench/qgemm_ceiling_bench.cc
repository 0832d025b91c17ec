// The int8 GEMM ceiling: q_gemm_simd (the variant this build's ISA flags
// choose, see q_gemm_simd.h) at the fixed-point model's GEMM shapes, int8 and
// int16 activations, with the model's epilogue (per-column bias and
// requantization), single thread; the scalar reference q_gemm beside it; and,
// where oneDNN is installed (libdnnl-dev), its int8 matmul at the same shapes
// (s8 x s8 -> s8 with per-channel output scales and a bias, weights in its
// own packed format made once outside the loop; OMP_NUM_THREADS=1 keeps it on
// one thread). bench/peers.py takes the best rate as the ceiling (GOP/s, 2 *
// M * N * K per GEMM) and the model's GEMM work against it.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>
#include <unordered_map>
#include <vector>

#include "i2x/kernels/q_gemm.h"
#include "i2x/kernels/q_gemm_packed.h"
#include "i2x/kernels/q_gemm_simd.h"
#if I2X_BENCH_DNNL
#include <dnnl.hpp>
#endif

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
  state.counters["GOPS"] =
      benchmark::Counter(ops / 1e9, benchmark::Counter::kIsIterationInvariantRate);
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

#if I2X_BENCH_DNNL
void BM_DnnlInt8(benchmark::State& state) {
  using dnnl::memory;
  const int64_t m = state.range(0), n = state.range(1), k = state.range(2);
  dnnl::engine eng(dnnl::engine::kind::cpu, 0);
  dnnl::stream strm(eng);
  const memory::desc a_md({m, k}, memory::data_type::s8, memory::format_tag::ab);
  const memory::desc b_any({k, n}, memory::data_type::s8, memory::format_tag::any);
  const memory::desc b_md({k, n}, memory::data_type::s8, memory::format_tag::ab);
  const memory::desc bias_md({1, n}, memory::data_type::s32, memory::format_tag::ab);
  const memory::desc c_md({m, n}, memory::data_type::s8, memory::format_tag::ab);
  dnnl::primitive_attr attr;
  attr.set_output_scales(1 << 1, std::vector<float>(static_cast<size_t>(n), 1.0f / 3000.0f));
  const dnnl::matmul::primitive_desc pd(dnnl::matmul::desc(a_md, b_any, bias_md, c_md), attr, eng);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> v(-127, 127);
  memory a(a_md, eng), b_plain(b_md, eng), b(pd.weights_desc(), eng), bias(bias_md, eng),
      c(c_md, eng);
  for (int64_t q = 0; q < m * k; ++q)
    static_cast<int8_t*>(a.get_data_handle())[q] = static_cast<int8_t>(v(rng));
  for (int64_t q = 0; q < k * n; ++q)
    static_cast<int8_t*>(b_plain.get_data_handle())[q] = static_cast<int8_t>(v(rng));
  for (int64_t q = 0; q < n; ++q) static_cast<int32_t*>(bias.get_data_handle())[q] = 1000;
  dnnl::reorder(b_plain, b).execute(strm, b_plain, b);  // its packing, once
  const dnnl::matmul mm(pd);
  const std::unordered_map<int, memory> args = {
      {DNNL_ARG_SRC, a}, {DNNL_ARG_WEIGHTS, b}, {DNNL_ARG_BIAS, bias}, {DNNL_ARG_DST, c}};
  for (auto _ : state) {
    mm.execute(strm, args);
    strm.wait();
  }
  const double ops = 2.0 * static_cast<double>(m * n * k);
  state.counters["GOPS"] =
      benchmark::Counter(ops / 1e9, benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel("oneDNN matmul s8");
}
BENCHMARK(BM_DnnlInt8)->Apply(Shapes)->Name("BM_QGemmDnnl_s8");
#endif

BENCHMARK(BM_QGemm<int8_t, true>)->Apply(Shapes)->Name("BM_QGemmSimd_s8");
BENCHMARK(BM_QGemm<int16_t, true>)->Apply(Shapes)->Name("BM_QGemmSimd_s16");
BENCHMARK(BM_QGemm<int8_t, false>)->Apply(Shapes)->Name("BM_QGemmRef_s8");
BENCHMARK(BM_QGemm<int16_t, false>)->Apply(Shapes)->Name("BM_QGemmRef_s16");

}  // namespace

BENCHMARK_MAIN();
