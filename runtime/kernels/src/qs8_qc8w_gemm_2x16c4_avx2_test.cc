// qs8 / qs16_qc8w_gemm_2x16c4_avx2 give q_gemm's bits (q_gemm_simd_test_common.h).
// This TU is compiled with -mavx2 on x86-64 and skips where the CPU lacks AVX2.
#include "i2x/kernels/qs8_qc8w_gemm_2x16c4_avx2.h"

#include "q_gemm_simd_test_common.h"

namespace i2x::kernels {
namespace {

#if defined(__AVX2__)
#define I2X_SKIP_WITHOUT_AVX2 \
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "this CPU has no AVX2"
I2X_QGEMM_VARIANT_TESTS(Qs8Qc8wGemm2x16c4Avx2, I2X_SKIP_WITHOUT_AVX2, qs8_qc8w_gemm_2x16c4_avx2,
                        qs16_qc8w_gemm_2x16c4_avx2)
#else
TEST(Qs8Qc8wGemm2x16c4Avx2, NotBuilt) { GTEST_SKIP() << "built without -mavx2"; }
#endif

}  // namespace
}  // namespace i2x::kernels
