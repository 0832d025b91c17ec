// qs8_qc8w_gemm_2x16c4_neon and qs16_qc8w_gemm_1x16c4_neon give q_gemm's
// bits (q_gemm_simd_test_common.h); aarch64 builds, under qemu-aarch64 here.
#include "i2x/kernels/qs8_qc8w_gemm_2x16c4_neon.h"

#include "q_gemm_simd_test_common.h"

namespace i2x::kernels {
namespace {

#if defined(__aarch64__)
#define I2X_NO_SKIP (void)0
I2X_QGEMM_VARIANT_TESTS(Qs8Qc8wGemmNeon, I2X_NO_SKIP, qs8_qc8w_gemm_2x16c4_neon,
                        qs16_qc8w_gemm_1x16c4_neon)
#else
TEST(Qs8Qc8wGemmNeon, NotBuilt) { GTEST_SKIP() << "not an aarch64 build"; }
#endif

}  // namespace
}  // namespace i2x::kernels
