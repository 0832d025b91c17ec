// The packed layout and the scalar GEMM on it (q_gemm_packed), and
// q_gemm_simd (whichever variant this build's flags choose: the scalar one on
// armv7, NEON / SDOT on aarch64, AVX2 / AVX-512 VNNI on x86-64 builds with
// those flags) give q_gemm's bits (q_gemm_simd_test_common.h).
#include "i2x/kernels/q_gemm_packed.h"

#include <cstdio>

#include "i2x/kernels/q_gemm_simd.h"
#include "q_gemm_simd_test_common.h"

namespace i2x::kernels {
namespace {

TEST(QGemmPacked, LayoutHoldsEveryElementAndZerosInThePadding) {
  const int64_t k = 7, n = 19;
  std::vector<int8_t> b(static_cast<size_t>(k * 21));
  for (size_t q = 0; q < b.size(); ++q) b[q] = static_cast<int8_t>(q % 251 - 125);
  std::vector<int8_t> packed(static_cast<size_t>(q_gemm_packed_size(k, n)), 99);
  EXPECT_EQ(packed.size(), 2u * 2u * 64u);
  q_gemm_pack_b(k, n, b.data(), 21, packed.data());
  int64_t nonzero_padding = 0;
  for (int64_t p = 0; p < 8; ++p) {
    for (int64_t j = 0; j < 32; ++j) {
      const int8_t v = q_gemm_packed_at(packed.data(), k, p, j);
      if (p < k && j < n) {
        EXPECT_EQ(v, b[static_cast<size_t>(p * 21 + j)]) << p << "," << j;
      } else {
        nonzero_padding += v != 0;
      }
    }
  }
  EXPECT_EQ(nonzero_padding, 0);
}

template <class TA, class TC>
void packed(int64_t m, int64_t n, int64_t k, const TA* a, int64_t lda, const int8_t* b, TC* c,
            int64_t ldc, const QGemmEpilogue& e) {
  q_gemm_packed<TA, TC>(m, n, k, a, lda, b, c, ldc, e);
}
template <class TC>
constexpr auto packed8 = packed<int8_t, TC>;
template <class TC>
constexpr auto packed16 = packed<int16_t, TC>;
template <class TC>
constexpr auto simd8 = q_gemm_simd<int8_t, TC>;
template <class TC>
constexpr auto simd16 = q_gemm_simd<int16_t, TC>;

#define I2X_NO_SKIP (void)0
I2X_QGEMM_VARIANT_TESTS(QGemmPacked, I2X_NO_SKIP, packed8, packed16)
I2X_QGEMM_VARIANT_TESTS(QGemmSimd, I2X_NO_SKIP, simd8, simd16)

TEST(QGemmSimd, SaysWhichVariantThisBuildRuns) {
  RecordProperty("qs8", q_gemm_simd_variant<int8_t>());
  RecordProperty("qs16", q_gemm_simd_variant<int16_t>());
  std::printf("q_gemm_simd: %s, %s\n", q_gemm_simd_variant<int8_t>(),
              q_gemm_simd_variant<int16_t>());
}

}  // namespace
}  // namespace i2x::kernels
