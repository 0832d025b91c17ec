// A direct register-tiled float GEMM, no packing: row-major A [M, K] times
// row-major B [K, N] into row-major C [M, N], with Gemm's alpha, a bias and
// ReLU / LeakyReLU fused into the store. Named as XNNPACK names its kernels
// (datatype, operation, tile): f32_gemm_ukernel<MR, NV> computes an MR-row,
// NV-vector tile; f32_gemm walks C in such tiles. Every C element is one
// running sum over k in order 0..K-1 (a multiply-add each where the target
// contracts them), then * alpha, + beta * bias, activation: the same
// operations as the reference triple loop up to FMA contraction.
//
// Meant for the model's shapes, where B is a small weight (K x N of a few
// thousand floats) that stays in cache while A streams past: there is no
// blocking over K or packing of either operand, so very large B belong to a
// blocked GEMM (matmul falls back to Eigen, see f32_gemm_fits).
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <utility>

#include "i2x/kernels/matmul.h"
#include "i2x/kernels/simd.h"

namespace i2x::kernels {

// The tile per target: MR rows of NV vectors of accumulators, plus NV vectors
// of B and one broadcast of A, within the vector registers. AVX-512 6 x 4 x 16
// (24 + 4 + 1 of 32 registers), aarch64 NEON 6 x 4 x 4 (of 32), AVX2 6 x 2 x 8
// (12 + 2 + 1 of 16), SSE / armv7 / generic 4 x 2 x 4 (of 16).
inline constexpr int kF32GemmMR = simd::kVectorRegisters >= 32 ? 6 : (simd::kF32Lanes >= 8 ? 6 : 4);
inline constexpr int kF32GemmNV = simd::kVectorRegisters >= 32 ? 4 : 2;
static_assert(kF32GemmMR * kF32GemmNV + kF32GemmNV + 1 <= simd::kVectorRegisters);

// True where f32_gemm is the better product: N holds at least one vector and
// B (K x N) fits in the second-level cache, which an unpacked walk needs.
inline bool f32_gemm_fits(int64_t k, int64_t n) {
  return n >= simd::kF32Lanes && k * n <= int64_t{64} * 1024;
}

// The epilogue of one stored value: alpha scales the sum, beta the bias.
inline simd::F32Vec f32_gemm_finish(simd::F32Vec y, float alpha, simd::F32Vec bias,
                                    const MatMulEpilogue& e) {
  if (alpha != 1.0f) y *= alpha;
  if (e.bias != nullptr) y += e.beta * bias;
  if (e.activation == Activation::kRelu) return y > 0.0f ? y : simd::F32Vec{};
  if (e.activation == Activation::kLeakyRelu) return simd::leaky_relu(y, e.activation_alpha);
  return y;
}

inline float f32_gemm_finish(float y, float alpha, float bias, const MatMulEpilogue& e) {
  if (alpha != 1.0f) y *= alpha;
  if (e.bias != nullptr) y += e.beta * bias;
  if (e.activation == Activation::kRelu) return y > 0.0f ? y : 0.0f;
  if (e.activation == Activation::kLeakyRelu) return y >= 0.0f ? y : y * e.activation_alpha;
  return y;
}

// C[MR, NV * lanes] = act(alpha * A[MR, K] * B[K, NV * lanes] + beta * bias):
// rows of A lda apart, of B ldb apart, of C ldc apart. `bias` points at the
// tile's element (0, 0) of e's bias (rows e.row_stride apart, columns 1 or 0
// apart as e.column_stride); e.activation is kNone, kRelu or kLeakyRelu.
template <int MR, int NV>
void f32_gemm_ukernel(int64_t k, const float* a, int64_t lda, const float* b, int64_t ldb, float* c,
                      int64_t ldc, float alpha, const float* bias, const MatMulEpilogue& e) {
  using simd::F32Vec;
  constexpr int L = simd::kF32Lanes;
  F32Vec acc[MR][NV];
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r) {
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) acc[r][v] = F32Vec{};
  }
  for (int64_t p = 0; p < k; ++p) {
    F32Vec bv[NV];
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) bv[v] = simd::load(b + p * ldb + v * L);
#pragma GCC unroll 8
    for (int r = 0; r < MR; ++r) {
      const F32Vec ar = simd::splat(a[r * lda + p]);
#pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) acc[r][v] += ar * bv[v];
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r) {
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) {
      F32Vec bias_v{};
      if (bias != nullptr) {
        const float* row = bias + r * e.row_stride;
        bias_v = e.column_stride != 0 ? simd::load(row + v * L) : simd::splat(row[0]);
      }
      simd::store(c + r * ldc + v * L, f32_gemm_finish(acc[r][v], alpha, bias_v, e));
    }
  }
}

namespace detail {

using F32GemmTile = void (*)(int64_t, const float*, int64_t, const float*, int64_t, float*, int64_t,
                             float, const float*, const MatMulEpilogue&);

template <int Rows, std::size_t... V>
constexpr std::array<F32GemmTile, sizeof...(V)> f32_gemm_tile_row(std::index_sequence<V...>) {
  return {&f32_gemm_ukernel<Rows, static_cast<int>(V) + 1>...};
}

template <std::size_t... R>
constexpr auto f32_gemm_tiles(std::index_sequence<R...>) {
  return std::array<std::array<F32GemmTile, kF32GemmNV>, sizeof...(R)>{
      f32_gemm_tile_row<static_cast<int>(R) + 1>(std::make_index_sequence<kF32GemmNV>{})...};
}

// [rows - 1][vectors - 1]: every tile up to MR x NV, for the M and N tails.
inline constexpr auto kF32GemmTiles = f32_gemm_tiles(std::make_index_sequence<kF32GemmMR>{});

}  // namespace detail

// C[M, N] = act(alpha * A[M, K] * B[K, N] + beta * bias) for row-major A
// (lda), B (ldb) and C (ldc), bias element (i, j) at
// e.bias[i * e.row_stride + j * e.column_stride] with column_stride 0 or 1,
// activation kNone, kRelu or kLeakyRelu. Where N is not a whole number of
// vectors the last vector ends at column N, overlapping the one before: the
// columns they share are computed twice, bit for bit the same. N below one
// vector is summed one element at a time (in the same k order).
inline void f32_gemm(int64_t m, int64_t n, int64_t k, const float* a, int64_t lda, const float* b,
                     int64_t ldb, float* c, int64_t ldc, float alpha, const MatMulEpilogue& e) {
  constexpr int L = simd::kF32Lanes;
  // Columns [j, j + nv * L) of every row, MR rows at a time.
  auto columns = [&](int64_t j, int64_t nv) {
    for (int64_t i = 0; i < m; i += kF32GemmMR) {
      const int64_t rows = std::min<int64_t>(kF32GemmMR, m - i);
      const float* bias =
          e.bias == nullptr ? nullptr : e.bias + i * e.row_stride + j * e.column_stride;
      detail::kF32GemmTiles[rows - 1][nv - 1](k, a + i * lda, lda, b + j, ldb, c + i * ldc + j, ldc,
                                              alpha, bias, e);
    }
  };
  const int64_t vectors = n / L;
  for (int64_t j = 0; j < vectors * L; j += int64_t{kF32GemmNV} * L) {
    columns(j, std::min<int64_t>(kF32GemmNV, vectors - j / L));
  }
  if (vectors > 0 && n % L != 0) columns(n - L, 1);
  if (vectors > 0) return;
  for (int64_t i = 0; i < m; ++i) {
    for (int64_t j = 0; j < n; ++j) {
      float acc = 0.0f;
      for (int64_t p = 0; p < k; ++p) acc += a[i * lda + p] * b[p * ldb + j];
      const float bias = e.bias == nullptr ? 0.0f : e.bias[i * e.row_stride + j * e.column_stride];
      c[i * ldc + j] = f32_gemm_finish(acc, alpha, bias, e);
    }
  }
}

}  // namespace i2x::kernels
