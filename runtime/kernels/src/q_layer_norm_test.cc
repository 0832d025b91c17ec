// The integer square root by its definition (exhaustive below 2^22, every
// edge above), and the integer LayerNorm on seeded random rows against a
// reference written here (Newton's square root, floor divisions) and
// against the float LayerNorm within a bound.
#include "i2x/kernels/q_layer_norm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "i2x/kernels/layer_norm.h"
#include "q_reference_for_test.h"

namespace i2x::kernels {
namespace {

// floor(sqrt(v)) is the r with r^2 <= v < (r + 1)^2, i.e. v - r^2 <= 2r.
void expect_floor_sqrt(uint64_t v) {
  const uint64_t r = q_isqrt(v);
  ASSERT_LE(r, 0xFFFFFFFFu);
  ASSERT_LE(r * r, v) << v;
  ASSERT_LE(v - r * r, 2 * r) << v;
}

TEST(QLayerNorm, IntegerSquareRootByItsDefinition) {
  for (uint64_t v = 0; v < (uint64_t{1} << 22); ++v) expect_floor_sqrt(v);
  std::mt19937_64 rng(41);
  for (int i = 0; i < 200000; ++i) {
    expect_floor_sqrt(rng() >> (i % 64));
    const uint64_t r = rng() >> 32;
    expect_floor_sqrt(r * r);
    if (r > 0) expect_floor_sqrt(r * r - 1);
  }
  EXPECT_EQ(q_isqrt(~uint64_t{0}), 0xFFFFFFFFu);
  EXPECT_EQ(q_isqrt(uint64_t{1} << 62), 1u << 31);
  EXPECT_EQ(q_isqrt((uint64_t{1} << 62) - 1), (1u << 31) - 1);
}

// floor(sqrt(v)) by Newton's iteration from above (independent of q_isqrt).
uint64_t newton_sqrt(uint64_t v) {
  if (v < 2) return v;
  uint64_t r = v / 2 < 0xFFFFFFFFu ? v / 2 : 0xFFFFFFFFu;
  while (true) {
    const uint64_t next = (r + v / r) / 2;
    if (next >= r) return r;
    r = next;
  }
}

struct Norm {
  int64_t epsilon;
  std::vector<QuantizedMultiplier> gamma;
  std::vector<int32_t> beta;
  QLayerNorm params() const {
    return {epsilon, gamma.data(), beta.empty() ? nullptr : beta.data()};
  }
};

template <class TIn, class TOut>
std::vector<TOut> reference(const std::vector<TIn>& x, int64_t n, const Norm& p) {
  std::vector<TOut> y(x.size());
  for (size_t o = 0; o * n < x.size(); ++o) {
    const TIn* in = x.data() + o * n;
    int64_t sum = 0;
    for (int64_t i = 0; i < n; ++i) sum += in[i];
    uint64_t squares = 0;
    for (int64_t i = 0; i < n; ++i) {
      const int64_t d = n * in[i] - sum;
      squares += static_cast<uint64_t>(d * d);
    }
    const uint64_t v = squares / n + static_cast<uint64_t>(n * n * p.epsilon);
    for (int64_t i = 0; i < n; ++i) {
      int64_t z = 0;
      if (v != 0) {
        int m = 0;
        while ((v << (2 * (m + 1))) < (uint64_t{1} << 62) && m < 31) ++m;
        const int64_t inv = qref::floor_div(qref::pow2(61), newton_sqrt(v << (2 * m)));
        const int s = 45 - m;
        z = qref::floor_div((n * in[i] - sum) * inv + qref::pow2(s - 1), qref::pow2(s));
      }
      const QuantizedMultiplier& g = p.gamma[static_cast<size_t>(i)];
      const int64_t scaled = qref::mbqm(static_cast<int32_t>(z), g.multiplier, g.shift);
      y[o * n + i] = static_cast<TOut>(
          qref::sat(scaled + (p.beta.empty() ? 0 : p.beta[static_cast<size_t>(i)]), kQMax<TOut>));
    }
  }
  return y;
}

// Against float: |y - y_float / s_y| <= 2.5 units. z_i is within 2^-16 of
// d_i / sqrt(V) (its own rounding plus the floor of the root and of the
// reciprocal, 2^-30 relative each, times |z| < 32); that error times
// gamma / s_y (below 1 here) is under 0.1 unit; the gamma multiplication's
// double rounding adds at most 1.5 units, beta's rounding 0.5, and epsilon's
// rounding to x units changes V by at most n^2 / 2 in an n^2 var of at least
// n^2 * 10^4 here: 5e-5 relative.
constexpr double kFloatBoundUnits = 2.5;

template <class TIn, class TOut>
void check_random_rows(uint32_t seed) {
  std::mt19937 rng(seed);
  double worst = 0;
  for (int64_t n : {1, 2, 3, 16, 33, 64, 256, 1024}) {
    const int64_t outer = n > 256 ? 3 : 9;
    const double scale_x = 0.01;
    std::uniform_int_distribution<int32_t> value(-kQMax<TIn>, kQMax<TIn>);
    std::uniform_real_distribution<double> g(-2.0, 2.0);
    std::vector<TIn> x(static_cast<size_t>(outer * n));
    for (size_t i = 0; i < x.size(); ++i) {
      // Row o spans 1 / (o + 1) of the range; row 0 of each is constant.
      const int64_t o = static_cast<int64_t>(i) / n;
      x[i] = static_cast<TIn>(o == 0 ? 37 : value(rng) / (1 + o % 4));
    }
    std::vector<double> gamma(static_cast<size_t>(n)), beta(static_cast<size_t>(n));
    for (double& v : gamma) v = g(rng);
    for (double& v : beta) v = g(rng) / 2;
    const double scale_y = (2.0 * std::sqrt(static_cast<double>(n)) + 1.0) / kQMax<TOut>;
    Norm p;
    p.epsilon = q_layer_norm_epsilon(1e-5, scale_x);
    for (int64_t i = 0; i < n; ++i) {
      p.gamma.push_back(q_layer_norm_gamma(gamma[static_cast<size_t>(i)], scale_y));
      p.beta.push_back(q_layer_norm_beta(beta[static_cast<size_t>(i)], scale_y));
    }
    std::vector<TOut> y(x.size());
    ASSERT_TRUE(q_layer_norm(outer, n, x.data(), p.params(), y.data()));
    ASSERT_EQ(y, (reference<TIn, TOut>(x, n, p))) << "n " << n;
    std::vector<float> xf(x.size()), yf(x.size()), gf(gamma.begin(), gamma.end()),
        bf(beta.begin(), beta.end());
    for (size_t i = 0; i < x.size(); ++i) xf[i] = static_cast<float>(x[i] * scale_x);
    layer_norm<float>(outer, n, 1e-5f, xf.data(), gf.data(), bf.data(), yf.data());
    for (size_t i = 0; i < x.size(); ++i) {
      const double want = std::fmax(-kQMax<TOut>, std::fmin(kQMax<TOut>, yf[i] / scale_y));
      const double error = std::abs(y[i] - want);
      ASSERT_LE(error, kFloatBoundUnits) << "n " << n << " at " << i;
      worst = std::max(worst, error);
    }
  }
  qref::report("layer_norm_worst_error_vs_float_units", worst);
}

TEST(QLayerNorm, Int16RowsMatchTheReferenceAndFloat) { check_random_rows<int16_t, int16_t>(42); }
TEST(QLayerNorm, Int16ToInt8RowsMatchTheReferenceAndFloat) {
  check_random_rows<int16_t, int8_t>(43);
}
TEST(QLayerNorm, Int8RowsMatchTheReferenceAndFloat) { check_random_rows<int8_t, int8_t>(44); }

TEST(QLayerNorm, ShapesBeyondTheLimitAreRefusedAndEmptyOnesWriteNothing) {
  std::vector<int16_t> x(2000, 5), y(2000, 9);
  std::vector<QuantizedMultiplier> g(2000, quantize_multiplier(1.0));
  const QLayerNorm p{0, g.data(), nullptr};
  EXPECT_FALSE(q_layer_norm(1, 1025, x.data(), p, y.data()));
  EXPECT_EQ(y[0], 9);
  EXPECT_TRUE(q_layer_norm(0, 64, x.data(), p, y.data()));
  EXPECT_TRUE(q_layer_norm(3, 0, x.data(), p, y.data()));
  EXPECT_EQ(y[0], 9);
  // A constant row with epsilon 0 (V = 0): z = 0, y = beta.
  const int32_t beta[4] = {1, -2, 3, 40000};
  const QLayerNorm with_beta{0, g.data(), beta};
  EXPECT_TRUE(q_layer_norm(1, 4, x.data(), with_beta, y.data()));
  EXPECT_EQ(y[0], 1);
  EXPECT_EQ(y[1], -2);
  EXPECT_EQ(y[2], 3);
  EXPECT_EQ(y[3], 32767);
}

}  // namespace
}  // namespace i2x::kernels
