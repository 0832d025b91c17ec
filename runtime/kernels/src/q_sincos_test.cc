// The sine table and the table sin / cos: every entry against sin, every
// phase against a reference written here and against sin, the phase map on
// seeded random inputs (negative ones wrap) and the whole kernel against
// float sin / cos.
#include "i2x/kernels/q_sincos.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "q_reference_for_test.h"

namespace i2x::kernels {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(QSinCos, EveryTableEntryIsCorrectlyRounded) {
  for (int i = 0; i <= 256; ++i) {
    EXPECT_LE(std::abs(kQSinQuarter[i] - 32767.0 * std::sin(i * kPi / 512)), 0.5 + 1e-9) << i;
  }
  EXPECT_EQ(kQSinQuarter[0], 0);
  EXPECT_EQ(kQSinQuarter[256], 32767);
}

int64_t reference_sin(int64_t phase) {
  const int64_t ph = ((phase % 65536) + 65536) % 65536;
  const int64_t quadrant = ph / 16384;
  const int64_t in_quadrant = ph % 16384;
  const int64_t p = quadrant == 1 || quadrant == 3 ? 16384 - in_quadrant : in_quadrant;
  const int64_t i = p / 64;
  const int64_t f = p % 64;
  int64_t v = kQSinQuarter[i];
  if (f != 0) v += qref::floor_div((kQSinQuarter[i + 1] - kQSinQuarter[i]) * f + 32, 64);
  return quadrant >= 2 ? -v : v;
}

// Within 1.16 units of 32767 sin: the entries are within 0.5, the chord of
// the concave quarter wave lies below it by at most 32767 (pi / 512)^2 / 8 =
// 0.154, the interpolation's rounding adds 0.5.
constexpr double kTableBoundUnits = 1.16;

TEST(QSinCos, EveryPhaseMatchesTheReferenceAndSin) {
  double worst = 0;
  for (uint32_t phase = 0; phase < 65536; ++phase) {
    const int16_t s = q_sin_turns(phase);
    ASSERT_EQ(s, reference_sin(phase)) << phase;
    ASSERT_EQ(q_cos_turns(phase), reference_sin(phase + 16384)) << phase;
    ASSERT_EQ(q_sin_turns(phase + 65536 * 7), s) << "wraps";
    const double error = std::abs(s - 32767.0 * std::sin(2 * kPi * phase / 65536));
    ASSERT_LE(error, kTableBoundUnits) << phase;
    worst = std::max(worst, error);
  }
  qref::report("sin_table_worst_error_units", worst);
  EXPECT_EQ(q_sin_turns(16384), 32767);
  EXPECT_EQ(q_sin_turns(49152), -32767);
  EXPECT_EQ(q_cos_turns(0), 32767);
  EXPECT_EQ(q_cos_turns(32768), -32767);
}

TEST(QSinCos, PhaseMapMatchesTheReferenceAndWrapsNegativeInputs) {
  std::mt19937 rng(51);
  std::uniform_real_distribution<double> log_scale(-12.0, 2.0);
  std::uniform_int_distribution<int32_t> any(std::numeric_limits<int32_t>::min(),
                                             std::numeric_limits<int32_t>::max());
  for (int i = 0; i < 2000; ++i) {
    const QPhase p = q_phase_params(std::pow(10.0, log_scale(rng)));
    ASSERT_GE(p.multiplier, 1 << 30);
    for (int j = 0; j < 50; ++j) {
      const int32_t x = any(rng) >> (j % 32);
      const int64_t want =
          qref::floor_div(int64_t{x} * p.multiplier + qref::pow2(p.shift - 1), qref::pow2(p.shift));
      ASSERT_EQ(q_phase(x, p), static_cast<uint32_t>(((want % 65536) + 65536) % 65536))
          << x << " " << p.multiplier << " " << p.shift;
    }
  }
  const QPhase quarter = q_phase_params(2 * kPi / 4);  // x = 1 is a quarter turn
  EXPECT_EQ(q_phase(1, quarter), 16384u);
  EXPECT_EQ(q_phase(-1, quarter), 49152u);
  EXPECT_EQ(q_phase(4, quarter), 0u);
  EXPECT_EQ(q_phase_params(0.0).multiplier, 0);
  EXPECT_EQ(q_phase_params(-1.0).multiplier, 0);
  EXPECT_EQ(q_phase_params(NAN).multiplier, 0);
}

// The light-time encoding: int16 seconds remaining (scale 0.01 s) times a
// per-channel constant 1 / (T (1/3)^d), sin and cos against float within
// 2.8 units: the table's 1.16 plus the phase's error (0.5 of its rounding,
// and the multiplier's 2^-31 relative times at most 2^31 turns / 2^16, 0.01
// here), 0.51 * 2 pi / 65536 rad, 1.6 units of 32767.
TEST(QSinCos, LightTimeEncodingMatchesFloatSinAndCos) {
  const double period = 120.0;
  const double factors[3] = {1 / period, 3 / period, 9 / period};
  const double scale_x = 0.01;
  std::vector<QPhase> phase;
  for (double f : factors) phase.push_back(q_phase_params(scale_x * f));
  std::vector<int16_t> x;
  for (int32_t t = -32767; t <= 32767; t += 7) {
    for (int c = 0; c < 3; ++c) x.push_back(static_cast<int16_t>(t));
  }
  const int64_t outer = static_cast<int64_t>(x.size()) / 3;
  std::vector<int16_t> s(x.size()), c(x.size());
  q_sincos(outer, 3, x.data(), phase.data(), 1, false, s.data());
  q_sincos(outer, 3, x.data(), phase.data(), 1, true, c.data());
  double worst = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double angle = x[i] * scale_x * factors[i % 3];
    const double es = std::abs(s[i] - 32767.0 * std::sin(angle));
    const double ec = std::abs(c[i] - 32767.0 * std::cos(angle));
    ASSERT_LE(es, 2.8) << x[i] << " channel " << i % 3;
    ASSERT_LE(ec, 2.8) << x[i] << " channel " << i % 3;
    worst = std::max({worst, es, ec});
  }
  qref::report("light_time_encoding_worst_error_units", worst);
  // One phase map for every channel (stride 0).
  int16_t one[3];
  q_sincos<int16_t>(1, 3, x.data(), phase.data(), 0, false, one);
  EXPECT_EQ(one[2], s[0]);
}

}  // namespace
}  // namespace i2x::kernels
