// The int8 GEMM on AArch64 with the dot product (SDOT; Cortex-A55 / A76,
// __ARM_FEATURE_DOTPROD): qs8_qc8w_gemm_4x16c4_neondot, q_gemm's arguments
// with B packed (q_gemm_packed.h) and q_gemm's bits. SDOT adds 4 int8 x int8
// products into each int32 lane without saturation, and the 16c4 layout is
// exactly what it reads (4 columns x 4 k per register), so the lanes are the
// column sums themselves. int16 activations use qs16_qc8w_gemm_1x16c4_neon;
// the epilogue is the NEON one.
#pragma once

#if defined(__aarch64__) && defined(__ARM_FEATURE_DOTPROD)

#include <arm_neon.h>

#include <cstdint>
#include <cstring>

#include "i2x/kernels/q_gemm_packed.h"
#include "i2x/kernels/qs8_qc8w_gemm_2x16c4_neon.h"

namespace i2x::kernels {

// 4 rows x 16 columns per block: 16 accumulators, 4 of B, 4 of A.
inline void qs8_qc8w_gemm_4x16c4_neondot_ukernel(int blocks, int64_t k, const int8_t* const* rows,
                                                 const int8_t* packed, int32_t* sums) {
  constexpr int MR = 4;
  const int64_t groups = q_gemm_packed_groups(k);
  for (int jb = 0; jb < blocks; ++jb) {
    const int8_t* b = packed + jb * groups * 64;
    int32x4_t acc[MR][4];
    for (auto& r : acc)
      for (auto& v : r) v = vdupq_n_s32(0);
    for (int64_t g = 0; g < groups; ++g) {
      int8x16_t bv[4];
      for (int q = 0; q < 4; ++q) bv[q] = vld1q_s8(b + g * 64 + q * 16);
      for (int r = 0; r < MR; ++r) {
        int8_t w[4];
        q_gemm_load_group(rows[r], g * 4, k, w);
        int32_t word;
        std::memcpy(&word, w, 4);
        const int8x16_t av = vreinterpretq_s8_s32(vdupq_n_s32(word));
        for (int q = 0; q < 4; ++q) acc[r][q] = vdotq_s32(acc[r][q], bv[q], av);
      }
    }
    for (int r = 0; r < MR; ++r) {
      for (int q = 0; q < 4; ++q) vst1q_s32(sums + r * kQGemmChunk + jb * 16 + q * 4, acc[r][q]);
    }
  }
}

template <class TC>
void qs8_qc8w_gemm_4x16c4_neondot(int64_t m, int64_t n, int64_t k, const int8_t* a, int64_t lda,
                                  const int8_t* packed, TC* c, int64_t ldc,
                                  const QGemmEpilogue& e) {
  q_gemm_packed_walk<4, 4>(
      m, n, k, a, lda, packed, c, ldc, e, false,
      [](int blocks, int64_t kk, const int8_t* const* rows, const int8_t* block, int32_t* sums,
         const QGemmColumns&) {
        qs8_qc8w_gemm_4x16c4_neondot_ukernel(blocks, kk, rows, block, sums);
      },
      [&](const int32_t* sums, int64_t cols, int64_t i, int64_t j0, const QGemmColumns& p,
          TC* c_row) { neon::finish_row<TC>(sums, cols, i, j0, p, e, c_row); });
}

}  // namespace i2x::kernels

#endif  // __aarch64__ && __ARM_FEATURE_DOTPROD
