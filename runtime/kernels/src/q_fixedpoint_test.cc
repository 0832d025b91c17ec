// The fixed-point helpers against the int64 floor-division reference, on the
// edges (saturation, ties of both signs, every shift) and on seeded random
// operands; quantize_multiplier against the real it encodes.
#include "i2x/kernels/q_fixedpoint.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "q_reference_for_test.h"

namespace i2x::kernels {
namespace {

constexpr int32_t kMin = std::numeric_limits<int32_t>::min();
constexpr int32_t kMax = std::numeric_limits<int32_t>::max();

TEST(QFixedPoint, DoublingHighMulSaturatesOnlyMinTimesMinAndRoundsTiesUp) {
  EXPECT_EQ(saturating_rounding_doubling_high_mul(kMin, kMin), kMax);
  EXPECT_EQ(saturating_rounding_doubling_high_mul(kMin, kMax), -kMax);
  EXPECT_EQ(saturating_rounding_doubling_high_mul(kMax, kMax), kMax - 1);
  // a * b = +-2^30 is exactly half a unit: up for both signs, as VQRDMULH.
  EXPECT_EQ(saturating_rounding_doubling_high_mul(1 << 15, 1 << 15), 1);
  EXPECT_EQ(saturating_rounding_doubling_high_mul(-(1 << 15), 1 << 15), 0);
  EXPECT_EQ(saturating_rounding_doubling_high_mul(3 << 15, 1 << 15), 2);
  EXPECT_EQ(saturating_rounding_doubling_high_mul(-(3 << 15), 1 << 15), -1);
}

TEST(QFixedPoint, DoublingHighMulMatchesTheReferenceOnRandomOperands) {
  std::mt19937 rng(1);
  std::uniform_int_distribution<int32_t> any(kMin, kMax);
  std::uniform_int_distribution<int32_t> small(-70000, 70000);
  for (int i = 0; i < 200000; ++i) {
    const int32_t a = any(rng);
    const int32_t b = i % 2 == 0 ? any(rng) : small(rng);
    ASSERT_EQ(saturating_rounding_doubling_high_mul(a, b), qref::srdhm(a, b)) << a << " " << b;
  }
}

TEST(QFixedPoint, RoundingDivideByPowerOfTwoRoundsTiesUpForEveryExponent) {
  std::mt19937 rng(2);
  std::uniform_int_distribution<int32_t> any(kMin, kMax);
  for (int e = 0; e <= 31; ++e) {
    const int64_t half = e == 0 ? 0 : qref::pow2(e - 1);
    for (int64_t x : {int64_t{0}, int64_t{1}, int64_t{-1}, int64_t{kMax}, int64_t{kMin}, half,
                      -half, 3 * half, -3 * half, half - 1, 1 - half}) {
      if (x < kMin || x > kMax) continue;
      ASSERT_EQ(rounding_divide_by_pot(static_cast<int32_t>(x), e), qref::rdbpot(x, e))
          << x << " / 2^" << e;
    }
    for (int i = 0; i < 20000; ++i) {
      const int32_t x = any(rng);
      ASSERT_EQ(rounding_divide_by_pot(x, e), qref::rdbpot(x, e)) << x << " / 2^" << e;
    }
  }
  // Ties go up, not away from zero as gemmlowp's scalar does.
  EXPECT_EQ(rounding_divide_by_pot(-2, 2), 0);
  EXPECT_EQ(rounding_divide_by_pot(2, 2), 1);
  EXPECT_EQ(rounding_divide_by_pot(kMax, 1), 1 << 30);
  EXPECT_EQ(rounding_divide_by_pot(kMin, 31), -1);
  EXPECT_EQ(rounding_divide_by_pot(kMax, 31), 1);
}

TEST(QFixedPoint, SaturatingLeftShiftSaturatesAtBothEnds) {
  EXPECT_EQ(saturating_left_shift(1, 30), 1 << 30);
  EXPECT_EQ(saturating_left_shift(1, 31), kMax);
  EXPECT_EQ(saturating_left_shift(-1, 31), kMin);
  EXPECT_EQ(saturating_left_shift(3, 30), kMax);
  EXPECT_EQ(saturating_left_shift(-3, 30), kMin);
  EXPECT_EQ(saturating_left_shift(-32768, 16), kMin);
  EXPECT_EQ(saturating_left_shift(32767, 16), 32767 * 65536);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int32_t> any(kMin, kMax);
  for (int s = 0; s <= 31; ++s) {
    for (int i = 0; i < 2000; ++i) {
      const int32_t x = any(rng) >> (i % 32);
      ASSERT_EQ(saturating_left_shift(x, s), qref::shl_saturated(x, s));
    }
  }
}

// Every multiplier shape: the extremes of the normalised range, negative, 0.
const int32_t kMultipliers[] = {1 << 30, (1 << 30) + 1, 1518500250, kMax, -(1 << 30), -kMax, 0};

TEST(QFixedPoint, MultiplyByQuantizedMultiplierMatchesTheReferenceForEveryShift) {
  std::mt19937 rng(4);
  std::uniform_int_distribution<int32_t> any(kMin, kMax);
  for (int32_t m : kMultipliers) {
    for (int shift = -31; shift <= 30; ++shift) {
      for (int i = 0; i < 3000; ++i) {
        const int32_t x = any(rng) >> (i % 31);
        ASSERT_EQ(multiply_by_quantized_multiplier(x, {m, shift}), qref::mbqm(x, m, shift))
            << x << " * " << m << " shift " << shift;
      }
    }
  }
}

// Double rounding is within one unit of x * m * 2^(shift - 31) rounded once.
TEST(QFixedPoint, DoubleRoundingIsWithinOneUnitOfSingleRounding) {
  std::mt19937 rng(5);
  std::uniform_int_distribution<int32_t> any(-(1 << 24), 1 << 24);
  std::uniform_int_distribution<int32_t> mult(1 << 30, kMax);
  int64_t differ = 0;
  for (int i = 0; i < 200000; ++i) {
    const int32_t x = any(rng);
    const int32_t m = mult(rng);
    const int shift = -(i % 31);
    const int n = 31 - shift;  // x m / 2^n
    const int64_t once = qref::floor_div(int64_t{x} * m + qref::pow2(n - 1), qref::pow2(n));
    const int32_t twice = multiply_by_quantized_multiplier(x, {m, shift});
    ASSERT_LE(std::llabs(twice - once), 1) << x << " " << m << " " << shift;
    differ += twice != once ? 1 : 0;
  }
  // Not a bound, a record: double rounding does differ now and then.
  EXPECT_GT(differ, 0);
}

// The small-input form over every int16 for every shape of multiplier and
// every shift: the reference's bits, and within 0.5 + 2^-(h+1) units of
// x * m * 2^(shift - 31) (exact: floor division of the int64 product).
TEST(QFixedPoint, MultiplySmallHasGuardBitsForEveryShift) {
  for (int32_t m : kMultipliers) {
    for (int shift = -31; shift <= 30; ++shift) {
      const QuantizedMultiplier q{m, shift};
      const int32_t h = small_multiplier_headroom(q);
      ASSERT_GE(h, 0);
      ASSERT_LE(h, 15);
      for (int32_t x = -32768; x <= 32767; x += (shift > -20 && shift < 10) ? 1 : 97) {
        const int32_t got = multiply_small_by_quantized_multiplier(x, q);
        ASSERT_EQ(got, qref::mbqm_small(x, m, shift)) << x << " * " << m << " shift " << shift;
        if (shift > 15) continue;  // the product saturates int32: nothing to compare
        // |got - x m 2^(shift-31)| * 2^(h+1) * 2^(31-shift) <= 2^(h+31-shift) + 2^(31-shift)
        const int n = 31 - shift;                // x m / 2^n, n in [16, 62]
        const int64_t product = int64_t{x} * m;  // < 2^46
        if (n >= 47) {
          ASSERT_LE(std::llabs(got), 1) << x << " shift " << shift;  // |x m / 2^n| < 1/2
          continue;
        }
        const int64_t diff = std::llabs(int64_t{got} * qref::pow2(n) - product);  // < 2^47
        ASSERT_LE(2 * diff, qref::pow2(n) + qref::pow2(n - h)) << x << " * " << m << " " << shift;
      }
    }
  }
}

TEST(QFixedPoint, QuantizeMultiplierEncodesTheRealToHalfAUnit) {
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> mantissa(0.5, 1.0);
  for (int i = 0; i < 20000; ++i) {
    const int e = -30 + i % 60;
    const double real = std::ldexp(mantissa(rng), e) * (i % 3 == 0 ? -1.0 : 1.0);
    const QuantizedMultiplier q = quantize_multiplier(real);
    ASSERT_GE(std::abs(q.multiplier), 1 << 30) << real;
    ASSERT_GE(q.shift, -31);
    ASSERT_LE(q.shift, 30);
    const double encoded = std::ldexp(static_cast<double>(q.multiplier), q.shift - 31);
    ASSERT_LE(std::abs(encoded - real), std::ldexp(1.0, q.shift - 32)) << real;
  }
}

TEST(QFixedPoint, QuantizeMultiplierEdges) {
  auto eq = [](QuantizedMultiplier q, int32_t m, int32_t s) {
    return q.multiplier == m && q.shift == s;
  };
  EXPECT_TRUE(eq(quantize_multiplier(0.5), 1 << 30, 0));
  EXPECT_TRUE(eq(quantize_multiplier(1.0), 1 << 30, 1));
  EXPECT_TRUE(eq(quantize_multiplier(-0.25), -(1 << 30), -1));
  // 1 - 2^-33 rounds up to 2^31: halved, one more shift.
  EXPECT_TRUE(eq(quantize_multiplier(1.0 - std::ldexp(1.0, -33)), 1 << 30, 1));
  EXPECT_TRUE(eq(quantize_multiplier(0.0), 0, 0));
  EXPECT_TRUE(eq(quantize_multiplier(std::nan("")), 0, 0));
  EXPECT_TRUE(eq(quantize_multiplier(INFINITY), 0, 0));
  EXPECT_TRUE(eq(quantize_multiplier(1e-12), 0, 0));  // below 2^-32
  EXPECT_TRUE(eq(quantize_multiplier(1e12), kMax, 30));
  EXPECT_TRUE(eq(quantize_multiplier(-1e12), -kMax, 30));
  // The identity: x * 1.0 is x for every int16 x (left shift 1, then exact).
  for (int32_t x = -32768; x <= 32767; ++x) {
    ASSERT_EQ(multiply_by_quantized_multiplier(x, quantize_multiplier(1.0)), x);
  }
}

TEST(QFixedPoint, SaturateSymmetricNeverGivesTheMostNegativeValue) {
  EXPECT_EQ(saturate_symmetric<int8_t>(-128), -127);
  EXPECT_EQ(saturate_symmetric<int8_t>(128), 127);
  EXPECT_EQ(saturate_symmetric<int8_t>(-5), -5);
  EXPECT_EQ(saturate_symmetric<int16_t>(-40000), -32767);
  EXPECT_EQ(saturate_symmetric<int16_t>(40000), 32767);
  EXPECT_EQ(saturate_symmetric<int32_t>(int64_t{kMin}), -kMax);
  EXPECT_EQ(saturate_symmetric<int32_t>(int64_t{1} << 40), kMax);
}

}  // namespace
}  // namespace i2x::kernels
