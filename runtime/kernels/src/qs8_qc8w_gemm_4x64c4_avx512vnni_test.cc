// qs8_qc8w_gemm_4x64c4_avx512vnni and qs16_qc8w_gemm_4x32c4_avx512vnni give
// q_gemm's bits (q_gemm_simd_test_common.h). This TU is compiled with
// -mavx512f -mavx512bw -mavx512vnni on x86-64 and skips where the CPU lacks them.
#include "i2x/kernels/qs8_qc8w_gemm_4x64c4_avx512vnni.h"

#include "q_gemm_simd_test_common.h"

namespace i2x::kernels {
namespace {

#if defined(__AVX512VNNI__)
#define I2X_SKIP_WITHOUT_VNNI                                                       \
  if (!__builtin_cpu_supports("avx512bw") || !__builtin_cpu_supports("avx512vnni")) \
  GTEST_SKIP() << "this CPU has no AVX-512 VNNI"
I2X_QGEMM_VARIANT_TESTS(Qs8Qc8wGemmAvx512Vnni, I2X_SKIP_WITHOUT_VNNI,
                        qs8_qc8w_gemm_4x64c4_avx512vnni, qs16_qc8w_gemm_4x32c4_avx512vnni)
#else
TEST(Qs8Qc8wGemmAvx512Vnni, NotBuilt) { GTEST_SKIP() << "built without -mavx512vnni"; }
#endif

}  // namespace
}  // namespace i2x::kernels
