#include "i2x/kernels/f32_gemm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace i2x::kernels {
namespace {

constexpr int L = simd::kF32Lanes;
constexpr float kGuard = 12345.0f;

struct Case {
  int64_t m, k, n;
  int64_t pad = 0;  // extra elements on every row of A, B and C
  float alpha = 1.0f;
  int bias = 0;  // 0 none, 1 per column, 2 per element, 3 scalar, 4 per row
  float beta = 1.0f;
  Activation activation = Activation::kNone;
};

// The naive triple loop, in double, with the epilogue in matmul's order.
void check(const Case& t, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const int64_t lda = t.k + t.pad, ldb = t.n + t.pad, ldc = t.n + t.pad;
  std::vector<float> a(static_cast<size_t>(t.m * lda + 1)), b(static_cast<size_t>(t.k * ldb + 1));
  std::vector<float> bias(static_cast<size_t>(std::max<int64_t>(1, t.m) * t.n));
  for (float& x : a) x = u(rng);
  for (float& x : b) x = u(rng);
  for (float& x : bias) x = u(rng);
  MatMulEpilogue e;
  e.activation = t.activation;
  e.activation_alpha = 0.125f;
  e.beta = t.beta;
  switch (t.bias) {
    case 1:
      e.bias = bias.data(), e.row_stride = 0, e.column_stride = 1;
      break;
    case 2:
      e.bias = bias.data(), e.row_stride = t.n, e.column_stride = 1;
      break;
    case 3:
      e.bias = bias.data(), e.row_stride = 0, e.column_stride = 0;
      break;
    case 4:
      e.bias = bias.data(), e.row_stride = 1, e.column_stride = 0;
      break;
    default:
      break;
  }
  std::vector<float> c(static_cast<size_t>(t.m * ldc + 1), kGuard);
  f32_gemm(t.m, t.n, t.k, a.data(), lda, b.data(), ldb, c.data(), ldc, t.alpha, e);
  for (int64_t i = 0; i < t.m; ++i) {
    for (int64_t j = 0; j < ldc; ++j) {
      const float got = c[static_cast<size_t>(i * ldc + j)];
      if (j >= t.n) {
        ASSERT_EQ(got, kGuard) << "wrote past column " << t.n << " at " << i << ", " << j;
        continue;
      }
      double acc = 0, magnitude = 0;
      for (int64_t p = 0; p < t.k; ++p) {
        const double x = static_cast<double>(a[static_cast<size_t>(i * lda + p)]) *
                         b[static_cast<size_t>(p * ldb + j)];
        acc += x;
        magnitude += std::abs(x);
      }
      double y = acc * t.alpha;
      if (e.bias != nullptr) {
        y += static_cast<double>(t.beta) * e.bias[i * e.row_stride + j * e.column_stride];
      }
      if (t.activation == Activation::kRelu) y = y > 0 ? y : 0;
      if (t.activation == Activation::kLeakyRelu) y = y >= 0 ? y : y * 0.125;
      ASSERT_NEAR(got, y, 1e-5 * (magnitude + 1.0))
          << "m " << t.m << " k " << t.k << " n " << t.n << " pad " << t.pad << " bias " << t.bias
          << " at " << i << ", " << j;
    }
  }
  ASSERT_EQ(c.back(), kGuard) << "wrote past the last row";
}

TEST(F32Gemm, MatchesTheNaiveLoopOnEveryTileAndTail) {
  uint32_t seed = 1;
  for (int64_t m : {0, 1, 2, 3, 4, 5, 6, 7, 11, 12, 13, 25, 64}) {
    for (int64_t n :
         {int64_t{1}, int64_t{L - 1}, int64_t{L}, int64_t{L + 1}, int64_t{2 * L}, int64_t{3 * L},
          int64_t{4 * L}, int64_t{5 * L + 3}, int64_t{9 * L}, int64_t{64}, int64_t{100}}) {
      for (int64_t k : {1, 2, 3, 6, 9, 64, 67}) {
        check({m, k, n}, seed++);
      }
    }
  }
}

TEST(F32Gemm, StridedOperands) {
  uint32_t seed = 100;
  for (int64_t pad : {1, 3, L}) {
    for (int64_t m : {1, 6, 7, 20}) {
      for (int64_t n : {int64_t{L}, int64_t{64}, int64_t{3 * L + 2}}) {
        check({m, 14, n, pad}, seed++);
      }
    }
  }
}

TEST(F32Gemm, FusedScaleBiasAndActivations) {
  uint32_t seed = 200;
  for (int bias : {0, 1, 2, 3, 4}) {
    for (Activation act : {Activation::kNone, Activation::kRelu, Activation::kLeakyRelu}) {
      for (float alpha : {1.0f, 0.25f}) {
        for (int64_t m : {1, 5, 6, 13}) {
          for (int64_t n : {int64_t{L}, int64_t{64}, int64_t{100}}) {
            check({m, 5, n, 0, alpha, bias, bias == 0 ? 1.0f : 1.5f, act}, seed++);
          }
        }
      }
    }
  }
}

TEST(F32Gemm, KZeroIsTheEpilogueOfZero) {
  // No products: every element is act(beta * bias).
  const float bias[4] = {1, -2, 3, -4};
  float c[4 * 16];
  MatMulEpilogue e;
  e.bias = bias;
  e.row_stride = 0;
  e.column_stride = 0;
  e.activation = Activation::kRelu;
  f32_gemm(4, 16, 0, nullptr, 0, nullptr, 16, c, 16, 1.0f, e);
  for (float x : c) EXPECT_EQ(x, 1.0f);
}

TEST(F32Gemm, ReluOfNegativeZeroAndNaN) {
  // ReLU as the graph's Relu through matmul: y > 0 ? y : 0, so NaN -> 0 and -0 -> +0.
  std::vector<float> a(L, 1.0f), b(static_cast<size_t>(L), 0.0f), c(static_cast<size_t>(L));
  b[0] = std::nanf("");
  b[1] = -0.0f;
  b[2] = -3.0f;
  b[3] = 2.0f;
  MatMulEpilogue e;
  e.activation = Activation::kRelu;
  f32_gemm(1, L, 1, a.data(), 1, b.data(), L, c.data(), L, 1.0f, e);
  EXPECT_EQ(c[0], 0.0f);
  EXPECT_FALSE(std::signbit(c[1]));
  EXPECT_EQ(c[2], 0.0f);
  EXPECT_EQ(c[3], 2.0f);
}

}  // namespace
}  // namespace i2x::kernels
