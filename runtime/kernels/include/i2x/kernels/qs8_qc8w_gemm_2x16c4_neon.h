// The integer GEMM on AArch64 NEON (Cortex-A53 / A72, no dot product):
// qs8_qc8w_gemm_2x16c4_neon (int8 activations: SMULL of 8 bytes then SADALP
// into int32, one product per int16 lane, which cannot overflow for any int8
// values) and qs16_qc8w_gemm_1x16c4_neon (int16: B widened by SXTL, SMLAL /
// SMLAL2 into int32), q_gemm's arguments with B packed (q_gemm_packed.h) and
// q_gemm's bits. Also the NEON epilogue, which the SDOT variant shares: the
// rounding steps are the instructions q_fixedpoint.h follows (SQADD, SQSHL,
// SQRDMULH, SRSHL), so each is one instruction on four lanes.
#pragma once

#if defined(__aarch64__) && defined(__ARM_NEON)

#include <arm_neon.h>

#include <cstdint>
#include <cstring>

#include "i2x/kernels/q_gemm_packed.h"

namespace i2x::kernels {
namespace neon {

// q_gemm_epilogue of 4 sums (columns jj .. jj + 3 of the chunk), in TC's range.
template <class TC>
inline int32x4_t epilogue4(int32x4_t acc, const int32_t* bias, int64_t jj, const QGemmColumns& p,
                           const QGemmEpilogue& e) {
  if (p.has_bias) acc = vqaddq_s32(acc, vld1q_s32(bias + jj));
  acc = vmaxq_s32(acc, vdupq_n_s32(-INT32_MAX));
  if (e.activation == Activation::kLeakyRelu) {
    const QuantizedMultiplier a = e.alpha;
    const int32x4_t neg = vrshlq_s32(
        vqrdmulhq_s32(vqshlq_s32(acc, vdupq_n_s32(q_left_shift_of(a))), vdupq_n_s32(a.multiplier)),
        vdupq_n_s32(-q_right_shift_of(a)));
    acc = vbslq_s32(vcltzq_s32(acc), neg, acc);
  }
  int32x4_t y = vrshlq_s32(
      vqrdmulhq_s32(vqshlq_s32(acc, vld1q_s32(p.left + jj)), vld1q_s32(p.multiplier + jj)),
      vnegq_s32(vld1q_s32(p.right + jj)));
  if (e.activation == Activation::kRelu) y = vmaxq_s32(y, vdupq_n_s32(0));
  y = vminq_s32(y, vdupq_n_s32(kQMax<TC>));
  return vmaxq_s32(y, vdupq_n_s32(-kQMax<TC>));
}

// The epilogue of one row of a chunk, 4 columns at a time.
template <class TC>
inline void finish_row(const int32_t* sums, int64_t cols, int64_t i, int64_t j0,
                       const QGemmColumns& p, const QGemmEpilogue& e, TC* c_row) {
  alignas(16) int32_t row_bias[kQGemmChunk];
  const int32_t* bias = p.bias;
  if (p.bias_per_row) {
    q_gemm_row_bias(i, j0, cols, e, row_bias);
    bias = row_bias;
  }
  for (int64_t jj = 0; jj < cols; jj += 4) {
    const int32x4_t y = epilogue4<TC>(vld1q_s32(sums + jj), bias, jj, p, e);
    TC out[4];
    const int16x4_t y16 = vmovn_s32(y);  // exact: in range already
    if constexpr (sizeof(TC) == 1) {
      const int8x8_t y8 = vmovn_s16(vcombine_s16(y16, y16));
      std::memcpy(out, &y8, 4);
    } else {
      std::memcpy(out, &y16, 8);
    }
    std::memcpy(c_row + jj, out, static_cast<size_t>(cols - jj < 4 ? cols - jj : 4) * sizeof(TC));
  }
}

}  // namespace neon

// 2 rows x 16 columns per block, 4 k per step: per row 8 accumulators of
// (column pair, k pair) lanes, pairwise-added at the end.
inline void qs8_qc8w_gemm_2x16c4_neon_ukernel(int blocks, int64_t k, const int8_t* const* rows,
                                              const int8_t* packed, int32_t* sums) {
  constexpr int MR = 2;
  const int64_t groups = q_gemm_packed_groups(k);
  for (int jb = 0; jb < blocks; ++jb) {
    const int8_t* b = packed + jb * groups * 64;
    int32x4_t acc[MR][8];
    for (auto& r : acc)
      for (auto& v : r) v = vdupq_n_s32(0);
    for (int64_t g = 0; g < groups; ++g) {
      int8x8_t bv[8];
      for (int q = 0; q < 8; ++q) bv[q] = vld1_s8(b + g * 64 + q * 8);
      for (int r = 0; r < MR; ++r) {
        int8_t w[4];
        q_gemm_load_group(rows[r], g * 4, k, w);
        int32_t word;
        std::memcpy(&word, w, 4);
        const int8x8_t av = vreinterpret_s8_s32(vdup_n_s32(word));
        for (int q = 0; q < 8; ++q) acc[r][q] = vpadalq_s16(acc[r][q], vmull_s8(av, bv[q]));
      }
    }
    for (int r = 0; r < MR; ++r) {
      for (int q = 0; q < 4; ++q) {
        // acc[2q]: columns 4q, 4q+1 (two halves each); acc[2q+1]: 4q+2, 4q+3.
        vst1q_s32(sums + r * kQGemmChunk + jb * 16 + q * 4,
                  vpaddq_s32(acc[r][2 * q], acc[r][2 * q + 1]));
      }
    }
  }
}

template <class TC>
void qs8_qc8w_gemm_2x16c4_neon(int64_t m, int64_t n, int64_t k, const int8_t* a, int64_t lda,
                               const int8_t* packed, TC* c, int64_t ldc, const QGemmEpilogue& e) {
  q_gemm_packed_walk<2, 4>(
      m, n, k, a, lda, packed, c, ldc, e, false,
      [](int blocks, int64_t kk, const int8_t* const* rows, const int8_t* block, int32_t* sums,
         const QGemmColumns&) { qs8_qc8w_gemm_2x16c4_neon_ukernel(blocks, kk, rows, block, sums); },
      [&](const int32_t* sums, int64_t cols, int64_t i, int64_t j0, const QGemmColumns& p,
          TC* c_row) { neon::finish_row<TC>(sums, cols, i, j0, p, e, c_row); });
}

// 1 row x 16 columns per block: one accumulator per column (4 k lanes).
inline void qs16_qc8w_gemm_1x16c4_neon_ukernel(int blocks, int64_t k, const int16_t* const* rows,
                                               const int8_t* packed, int32_t* sums) {
  const int64_t groups = q_gemm_packed_groups(k);
  for (int jb = 0; jb < blocks; ++jb) {
    const int8_t* b = packed + jb * groups * 64;
    int32x4_t acc[16];
    for (auto& v : acc) v = vdupq_n_s32(0);
    for (int64_t g = 0; g < groups; ++g) {
      int16_t w[4];
      q_gemm_load_group(rows[0], g * 4, k, w);
      const int16x4_t a4 = vld1_s16(w);
      const int16x8_t a8 = vcombine_s16(a4, a4);
      for (int q = 0; q < 8; ++q) {
        const int16x8_t bw = vmovl_s8(vld1_s8(b + g * 64 + q * 8));  // columns 2q, 2q+1
        acc[2 * q] = vmlal_s16(acc[2 * q], vget_low_s16(bw), a4);
        acc[2 * q + 1] = vmlal_high_s16(acc[2 * q + 1], bw, a8);
      }
    }
    for (int q = 0; q < 4; ++q) {
      vst1q_s32(sums + jb * 16 + q * 4, vpaddq_s32(vpaddq_s32(acc[4 * q], acc[4 * q + 1]),
                                                   vpaddq_s32(acc[4 * q + 2], acc[4 * q + 3])));
    }
  }
}

template <class TC>
void qs16_qc8w_gemm_1x16c4_neon(int64_t m, int64_t n, int64_t k, const int16_t* a, int64_t lda,
                                const int8_t* packed, TC* c, int64_t ldc, const QGemmEpilogue& e) {
  q_gemm_packed_walk<1, 4>(
      m, n, k, a, lda, packed, c, ldc, e, false,
      [](int blocks, int64_t kk, const int16_t* const* rows, const int8_t* block, int32_t* sums,
         const QGemmColumns&) {
        qs16_qc8w_gemm_1x16c4_neon_ukernel(blocks, kk, rows, block, sums);
      },
      [&](const int32_t* sums, int64_t cols, int64_t i, int64_t j0, const QGemmColumns& p,
          TC* c_row) { neon::finish_row<TC>(sums, cols, i, j0, p, e, c_row); });
}

}  // namespace i2x::kernels

#endif  // __aarch64__ && __ARM_NEON
