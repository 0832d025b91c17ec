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

// The epilogue forms the AVX-512 kernels choose per chunk of columns, each
// against q_gemm: the fast one with every right shift >= 1 (the high-word
// form), with some right shifts 0, and the general walk (a left shift or an
// inexact bias in one chunk only: the whole call falls back); M from 0 to
// past a tile, N across chunks, K small and the model's, ReLU or none.
template <class TA, class TC, class Kernel>
void check_epilogue_forms(uint32_t seed, Kernel kernel) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> high(1e-6, 0.49), low(0.5, 0.99);
  for (int form = 0; form < 4; ++form) {
    for (const int64_t m : {0, 1, 3, 4, 37}) {
      for (const int64_t n : {1, 17, 64, 100}) {
        for (const int64_t k : {3, 6, 64}) {
          qgemm_test::Case<TA, TC> c = qgemm_test::make_case<TA, TC>(
              &rng, {m, n, k, k, n, n}, 1 + 4 * (form % 2), qgemm_test::Values::kRandom);
          for (int64_t j = 0; j < n; ++j) {
            // form 0: every shift < 0; 1: shifts 0 and -1 mixed; 2: one column
            // past the first chunk with a left shift; 3: a bias that may overflow.
            c.requant[j] = quantize_multiplier(form == 1 && j % 3 == 0 ? low(rng) : high(rng));
          }
          if (form == 2) c.requant[n - 1] = quantize_multiplier(3.0);
          if (form == 3) c.bias[n - 1] = INT32_MAX - 5;
          c.e.requant = c.requant.data();
          c.e.requant_stride = 1;
          c.check(kernel);
          if (testing::Test::HasFatalFailure()) return;
        }
      }
    }
  }
}

TEST(Qs8Qc8wGemmAvx512Vnni, EveryEpilogueFormMatchesQGemm) {
  I2X_SKIP_WITHOUT_VNNI;
  check_epilogue_forms<int8_t, int8_t>(41, qs8_qc8w_gemm_4x64c4_avx512vnni<int8_t>);
  check_epilogue_forms<int8_t, int16_t>(42, qs8_qc8w_gemm_4x64c4_avx512vnni<int16_t>);
  check_epilogue_forms<int16_t, int16_t>(43, qs16_qc8w_gemm_4x32c4_avx512vnni<int16_t>);
  check_epilogue_forms<int16_t, int8_t>(44, qs16_qc8w_gemm_4x32c4_avx512vnni<int8_t>);
}
#else
TEST(Qs8Qc8wGemmAvx512Vnni, NotBuilt) { GTEST_SKIP() << "built without -mavx512vnni"; }
#endif

}  // namespace
}  // namespace i2x::kernels
