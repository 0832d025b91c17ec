// qs8_qc8w_gemm_4x16c4_neondot gives q_gemm's bits (q_gemm_simd_test_common.h).
// Compiled with -march=armv8.2-a+dotprod, run under qemu-aarch64 -cpu max;
// skips where the CPU lacks the dot product (HWCAP_ASIMDDP).
#include "i2x/kernels/qs8_qc8w_gemm_4x16c4_neondot.h"

#include <sys/auxv.h>

#include "q_gemm_simd_test_common.h"

namespace i2x::kernels {
namespace {

#if defined(__ARM_FEATURE_DOTPROD)
#ifndef HWCAP_ASIMDDP
#define HWCAP_ASIMDDP (1 << 20)
#endif
#define I2X_SKIP_WITHOUT_SDOT \
  if ((getauxval(AT_HWCAP) & HWCAP_ASIMDDP) == 0) GTEST_SKIP() << "this CPU has no SDOT"
I2X_QGEMM_VARIANT_TESTS(Qs8Qc8wGemmNeondot, I2X_SKIP_WITHOUT_SDOT, qs8_qc8w_gemm_4x16c4_neondot,
                        qs16_qc8w_gemm_1x16c4_neon)
#else
TEST(Qs8Qc8wGemmNeondot, NotBuilt) { GTEST_SKIP() << "built without the dot product"; }
#endif

}  // namespace
}  // namespace i2x::kernels
