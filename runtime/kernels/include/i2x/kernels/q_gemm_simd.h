// q_gemm_simd<TA, TC>: the integer GEMM the generated fixed-point model
// calls, on a B packed at generation time (q_gemm_packed.h). Which variant
// runs is chosen at build time by the ISA flags the board profile compiles
// with, never at run time; every one gives q_gemm's bits:
//   AVX-512 VNNI (-march with avx512vnni): qs8_qc8w_gemm_4x64c4_avx512vnni,
//                                          qs16_qc8w_gemm_4x32c4_avx512vnni
//   AVX2:                                  qs{8,16}_qc8w_gemm_2x16c4_avx2
//   AArch64 with the dot product (SDOT):   qs8_qc8w_gemm_4x16c4_neondot
//   AArch64 NEON:                          qs8_qc8w_gemm_2x16c4_neon,
//                                          qs16_qc8w_gemm_1x16c4_neon (also with SDOT)
//   otherwise (armv7, generic x86-64):     the scalar q_gemm_packed.
// K beyond kQGemmMaxK<TA> (int32 sums could overflow) takes the scalar path,
// which sums in int64 (the generator rejects such K anyway).
#pragma once

#include <cstdint>
#include <type_traits>

#include "i2x/kernels/q_gemm_packed.h"

#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512VNNI__)
#include "i2x/kernels/qs8_qc8w_gemm_4x64c4_avx512vnni.h"
#define I2X_QGEMM_AVX512VNNI 1
#elif defined(__AVX2__)
#include "i2x/kernels/qs8_qc8w_gemm_2x16c4_avx2.h"
#define I2X_QGEMM_AVX2 1
#elif defined(__aarch64__) && defined(__ARM_NEON)
#include "i2x/kernels/qs8_qc8w_gemm_2x16c4_neon.h"
#define I2X_QGEMM_NEON 1
#if defined(__ARM_FEATURE_DOTPROD)
#include "i2x/kernels/qs8_qc8w_gemm_4x16c4_neondot.h"
#define I2X_QGEMM_NEONDOT 1
#endif
#endif

namespace i2x::kernels {

// The name of the variant q_gemm_simd<TA, ...> runs in this build (benches, reports).
template <class TA>
constexpr const char* q_gemm_simd_variant() {
  constexpr bool s8 = std::is_same_v<TA, int8_t>;
#if defined(I2X_QGEMM_AVX512VNNI)
  return s8 ? "qs8_qc8w_gemm_4x64c4_avx512vnni" : "qs16_qc8w_gemm_4x32c4_avx512vnni";
#elif defined(I2X_QGEMM_AVX2)
  return s8 ? "qs8_qc8w_gemm_2x16c4_avx2" : "qs16_qc8w_gemm_2x16c4_avx2";
#elif defined(I2X_QGEMM_NEONDOT)
  return s8 ? "qs8_qc8w_gemm_4x16c4_neondot" : "qs16_qc8w_gemm_1x16c4_neon";
#elif defined(I2X_QGEMM_NEON)
  return s8 ? "qs8_qc8w_gemm_2x16c4_neon" : "qs16_qc8w_gemm_1x16c4_neon";
#else
  (void)s8;
  return "q_gemm_packed";
#endif
}

template <class TA, class TC>
void q_gemm_simd(int64_t m, int64_t n, int64_t k, const TA* a, int64_t lda, const int8_t* packed,
                 TC* c, int64_t ldc, const QGemmEpilogue& e) {
  static_assert(std::is_same_v<TA, int8_t> || std::is_same_v<TA, int16_t>);
  if (m <= 0 || n <= 0) return;
  if (k > kQGemmMaxK<TA>) return q_gemm_packed<TA, TC>(m, n, k, a, lda, packed, c, ldc, e);
  constexpr bool s8 = std::is_same_v<TA, int8_t>;
#if defined(I2X_QGEMM_AVX512VNNI)
  if constexpr (s8) {
    qs8_qc8w_gemm_4x64c4_avx512vnni<TC>(m, n, k, a, lda, packed, c, ldc, e);
  } else {
    qs16_qc8w_gemm_4x32c4_avx512vnni<TC>(m, n, k, a, lda, packed, c, ldc, e);
  }
#elif defined(I2X_QGEMM_AVX2)
  if constexpr (s8) {
    qs8_qc8w_gemm_2x16c4_avx2<TC>(m, n, k, a, lda, packed, c, ldc, e);
  } else {
    qs16_qc8w_gemm_2x16c4_avx2<TC>(m, n, k, a, lda, packed, c, ldc, e);
  }
#elif defined(I2X_QGEMM_NEON)
  if constexpr (s8) {
#if defined(I2X_QGEMM_NEONDOT)
    qs8_qc8w_gemm_4x16c4_neondot<TC>(m, n, k, a, lda, packed, c, ldc, e);
#else
    qs8_qc8w_gemm_2x16c4_neon<TC>(m, n, k, a, lda, packed, c, ldc, e);
#endif
  } else {
    qs16_qc8w_gemm_1x16c4_neon<TC>(m, n, k, a, lda, packed, c, ldc, e);
  }
#else
  (void)s8;
  q_gemm_packed<TA, TC>(m, n, k, a, lda, packed, c, ldc, e);
#endif
}

}  // namespace i2x::kernels
