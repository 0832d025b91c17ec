// The integer GEMM of the fixed-point path, the scalar reference that defines
// its bits: C[M, N] = act(A[M, K] * B[K, N] + bias) requantized, for int8
// (qs8) or int16 (qs16) activations A and int8 weights B with one scale per
// output channel (column j, qc8w), int32 accumulation and an int32 bias.
// Strides as f32_gemm takes them (row-major A, B, C with lda, ldb, ldc; the
// bias element (i, j) at bias[i * row_stride + j * column_stride]). A SIMD
// variant (qs8_qc8w_gemm_<tile>_<isa>, see README.md) takes the same
// arguments except that B comes packed at generation time (q_gemm_packed.h;
// q_gemm_simd.h picks the variant at build time) and gives the same bits.
#pragma once

#include <cstdint>

#include "i2x/kernels/matmul.h"
#include "i2x/kernels/q_fixedpoint.h"

namespace i2x::kernels {

// The most K for which the int32 sum of K products can never overflow, for
// any int8 / int16 values (|a * b| <= 128 * 32768 for int16, 128 * 128 for
// int8): 511 for int16 activations, 131071 for int8. A SIMD variant
// accumulates in int32 and is exact within it; the generator checks K against
// it at generation time (the reference sums in int64 and saturates, so even
// beyond it nothing is undefined).
template <class TA>
inline constexpr int64_t kQGemmMaxK = int64_t{2147483647} /
                                      (int64_t{128} * (int64_t{kQMax<TA>} + 1));

struct QGemmEpilogue {
  const int32_t* bias = nullptr;  // null: no bias
  int64_t bias_row_stride = 0;
  int64_t bias_column_stride = 1;
  // Column j requantizes by requant[j * requant_stride]: scale_a *
  // scale_b[j] / scale_c (stride 1 per channel, 0 per tensor).
  const QuantizedMultiplier* requant = nullptr;
  int64_t requant_stride = 1;
  Activation activation = Activation::kNone;  // kNone, kRelu or kLeakyRelu
  QuantizedMultiplier alpha{};                // LeakyReLU slope, on the int32 sum
};

// One output element from its exact sum over k: acc = saturate32(sum +
// bias); LeakyReLU multiplies a negative acc by alpha
// (multiply_by_quantized_multiplier, rounded as it says); then acc is
// requantized by the column's multiplier, ReLU clamps below at 0, and the
// result saturates to TC's symmetric range. SIMD variants call this too.
template <class TC>
inline TC q_gemm_epilogue(int64_t sum, int64_t i, int64_t j, const QGemmEpilogue& e) {
  if (e.bias != nullptr) sum += e.bias[i * e.bias_row_stride + j * e.bias_column_stride];
  int32_t acc = saturate_symmetric<int32_t>(sum);
  if (e.activation == Activation::kLeakyRelu && acc < 0) {
    acc = multiply_by_quantized_multiplier(acc, e.alpha);
  }
  int32_t y = multiply_by_quantized_multiplier(acc, e.requant[j * e.requant_stride]);
  if (e.activation == Activation::kRelu && y < 0) y = 0;
  return saturate_symmetric<TC>(y);
}

// Columns of C per accumulator block (a stack array of that many sums).
inline constexpr int64_t kQGemmColumnBlock = 64;

// One row of C over columns [j0, j0 + nb), nb <= kQGemmColumnBlock: the sums accumulated along K
// with B's rows read contiguously (the compiler vectorises the inner loop), in Acc (int32 where k
// <= kQGemmMaxK<TA>: exact; int64 beyond).
template <class Acc, class TA, class TC>
void q_gemm_row_block(int64_t i, int64_t j0, int64_t nb, int64_t k, const TA* a_row,
                      const int8_t* b, int64_t ldb, TC* c_row, const QGemmEpilogue& e) {
  Acc acc[kQGemmColumnBlock] = {};
  for (int64_t p = 0; p < k; ++p) {
    const Acc av = a_row[p];
    const int8_t* b_row = b + p * ldb + j0;
    for (int64_t jj = 0; jj < nb; ++jj) acc[jj] += av * Acc{b_row[jj]};
  }
  for (int64_t jj = 0; jj < nb; ++jj)
    c_row[j0 + jj] = q_gemm_epilogue<TC>(int64_t{acc[jj]}, i, j0 + jj, e);
}

// C = act(A * B + bias) requantized, as above; every sum is exact (int32 for
// k <= kQGemmMaxK<TA>, int64 beyond), so any summation order, blocking or
// SIMD split of K gives the same bits. M, N or K may be 0.
template <class TA, class TC>
void q_gemm(int64_t m, int64_t n, int64_t k, const TA* a, int64_t lda, const int8_t* b, int64_t ldb,
            TC* c, int64_t ldc, const QGemmEpilogue& e) {
  constexpr int64_t kBlock = kQGemmColumnBlock;
  for (int64_t i = 0; i < m; ++i) {
    for (int64_t j0 = 0; j0 < n; j0 += kBlock) {
      const int64_t nb = n - j0 < kBlock ? n - j0 : kBlock;
      if (k <= kQGemmMaxK<TA>) {
        q_gemm_row_block<int32_t>(i, j0, nb, k, a + i * lda, b, ldb, c + i * ldc, e);
      } else {
        q_gemm_row_block<int64_t>(i, j0, nb, k, a + i * lda, b, ldb, c + i * ldc, e);
      }
    }
  }
}

}  // namespace i2x::kernels
