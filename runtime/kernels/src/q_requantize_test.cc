// Requantization against the int64 reference: exhaustive over every int16
// (and int8) input for a set of multipliers and shifts, with saturation at
// both ends and within half a unit (plus the guard bits' 2^-16) of exact; per-channel int32
// requantization on seeded random data; the float boundary's rounding, saturation and counting.
#include "i2x/kernels/q_requantize.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "q_reference_for_test.h"

namespace i2x::kernels {
namespace {

// Scales from a 256x reduction to a 256x growth, normalised edges and a negative.
const double kReals[] = {1.0 / 256, 0.0078125, 0.1,           0.3333333,     0.5,   0.9999, 1.0,
                         1.7,       3.0,       127.0 / 32767, 32767.0 / 127, 255.9, -0.75};

template <class TIn, class TOut>
void check_every_input(double real) {
  const QuantizedMultiplier m = quantize_multiplier(real);
  std::vector<TIn> x;
  for (int32_t v = -kQMax<TIn> - 1; v <= kQMax<TIn>; ++v) x.push_back(static_cast<TIn>(v));
  std::vector<TOut> y(x.size());
  q_rescale(static_cast<int64_t>(x.size()), x.data(), m, y.data());
  bool low = false, high = false;
  for (size_t i = 0; i < x.size(); ++i) {
    const int64_t want = qref::sat(qref::mbqm_small(x[i], m.multiplier, m.shift), kQMax<TOut>);
    ASSERT_EQ(y[i], want) << "x " << int{x[i]} << " real " << real;
    // Within 0.5 + 2^-(h+1) units of x times the encoded multiplier (exact in double).
    const double exact = x[i] * std::ldexp(static_cast<double>(m.multiplier), m.shift - 31);
    const double clamped = std::fmax(-kQMax<TOut>, std::fmin(kQMax<TOut>, exact));
    ASSERT_LE(std::abs(y[i] - clamped), 0.5 + std::ldexp(1.0, -small_multiplier_headroom(m) - 1))
        << "x " << int{x[i]} << " real " << real;
    low |= y[i] == -kQMax<TOut>;
    high |= y[i] == kQMax<TOut>;
  }
  // Growing the range saturates at both ends, never at -kQMax - 1.
  if (std::abs(real) * kQMax < TIn >> kQMax<TOut> + 1) {
    EXPECT_TRUE(low && high) << real;
  }
}

TEST(QRequantize, RescaleInt16ToInt8OverEveryInput) {
  for (double r : kReals) check_every_input<int16_t, int8_t>(r);
}

TEST(QRequantize, RescaleInt16ToInt16OverEveryInput) {
  for (double r : kReals) check_every_input<int16_t, int16_t>(r);
}

TEST(QRequantize, RescaleInt8ToInt16AndInt8OverEveryInput) {
  for (double r : kReals) {
    check_every_input<int8_t, int16_t>(r);
    check_every_input<int8_t, int8_t>(r);
  }
}

// Over every int16 input times 2^k (the int32 accumulators' magnitudes) and
// every shift of the multiplier 0.75 * 2^(shift): int32 -> int8 and int16.
TEST(QRequantize, Int32ToInt8AndInt16ForEveryShift) {
  for (int shift = -31; shift <= 30; shift += 1) {
    const QuantizedMultiplier m{1610612736, shift};  // 0.75 * 2^shift
    for (int k : {0, 8, 15}) {
      std::vector<int32_t> x;
      for (int32_t v = -32768; v <= 32767; ++v) x.push_back(v * (1 << k));
      std::vector<int8_t> y8(x.size());
      std::vector<int16_t> y16(x.size());
      const int64_t n = static_cast<int64_t>(x.size());
      q_requantize(1, n, x.data(), &m, 0, y8.data());
      q_requantize(n, 1, x.data(), &m, 1, y16.data());
      for (size_t i = 0; i < x.size(); ++i) {
        const int64_t r = qref::mbqm(x[i], m.multiplier, m.shift);
        ASSERT_EQ(y8[i], qref::sat(r, 127)) << x[i] << " shift " << shift;
        ASSERT_EQ(y16[i], qref::sat(r, 32767)) << x[i] << " shift " << shift;
      }
    }
  }
}

TEST(QRequantize, PerChannelMultipliersOnRandomAccumulators) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int32_t> acc(std::numeric_limits<int32_t>::min(),
                                             std::numeric_limits<int32_t>::max());
  std::uniform_real_distribution<double> scale(1e-7, 1e-2);
  for (int64_t channels : {1, 3, 16, 17}) {
    const int64_t outer = 37;
    std::vector<QuantizedMultiplier> m;
    for (int64_t c = 0; c < channels; ++c) m.push_back(quantize_multiplier(scale(rng)));
    std::vector<int32_t> x(static_cast<size_t>(outer * channels));
    for (int32_t& v : x) v = acc(rng) >> (rng() % 24);
    std::vector<int8_t> y(x.size());
    q_requantize(outer, channels, x.data(), m.data(), 1, y.data());
    for (int64_t o = 0; o < outer; ++o) {
      for (int64_t c = 0; c < channels; ++c) {
        const size_t i = static_cast<size_t>(o * channels + c);
        const QuantizedMultiplier& q = m[static_cast<size_t>(c)];
        ASSERT_EQ(y[i], qref::sat(qref::mbqm(x[i], q.multiplier, q.shift), 127));
      }
    }
  }
  q_requantize<int8_t>(0, 5, nullptr, nullptr, 1, nullptr);  // zero rows: nothing read
}

TEST(QRequantize, QuantizeRoundsTiesToEvenSaturatesAndCounts) {
  const float x[] = {0.5f,   1.5f,  2.5f, -0.5f,    -1.5f,     126.4f,  126.6f, 127.4f,
                     127.5f, -1e9f, NAN,  INFINITY, -INFINITY, -127.0f, 0.0f};
  int8_t y[std::size(x)];
  const int64_t saturated = q_quantize<int8_t>(std::size(x), x, 1.0f, y);
  const int8_t want[] = {0, 2, 2, 0, -2, 126, 127, 127, 127, -127, 0, 127, -127, -127, 0};
  for (size_t i = 0; i < std::size(x); ++i) EXPECT_EQ(y[i], want[i]) << i;
  EXPECT_EQ(saturated, 5);  // 127.5 (rounds to 128), -1e9, NaN, +inf, -inf
  int16_t z[3];
  const float w[] = {0.001f, -0.0125f, 40.0f};
  EXPECT_EQ(q_quantize<int16_t>(3, w, 1000.0f, z), 1);
  EXPECT_EQ(z[0], 1);
  EXPECT_EQ(z[1], -12);
  EXPECT_EQ(z[2], 32767);
  float back[3];
  q_dequantize(3, z, 0.001f, back);
  EXPECT_EQ(back[1], -12 * 0.001f);
  EXPECT_EQ(back[2], 32767 * 0.001f);
}

}  // namespace
}  // namespace i2x::kernels

namespace i2x::kernels {
namespace {

TEST(QRequantize, MaskFromFloatIsZeroOrOneAndCountsOddValues) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const float x[] = {0.0f, 1.0f, -0.0f, 0.5f, 0.49999997f, 7.0f, -3.0f, nan, inf, -inf, 1.0f};
  const uint8_t want[] = {0, 1, 0, 1, 0, 1, 0, 0, 1, 0, 1};
  uint8_t y[11] = {};
  EXPECT_EQ(q_mask_from_float(11, x, y), 7);  // all but the 0, 1, -0, 1
  for (int i = 0; i < 11; ++i) EXPECT_EQ(y[i], want[i]) << i;
}

}  // namespace
}  // namespace i2x::kernels
