// The exp tables and the integer softmax: every table entry against exp,
// the table exp over its whole domain against the int64 reference and
// against exp, and the masked softmax on seeded random rows (int8 and int16,
// masks, rows fully masked, zero and one key, the longest axis) against a
// reference written here, and against the float softmax within a bound.
#include "i2x/kernels/q_softmax.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "q_reference_for_test.h"
#include "q_softmax_reference_for_test.h"

namespace i2x::kernels {
namespace {

using qref::reference_exp;
using qref::reference_row;

TEST(QSoftmax, EveryExpTableEntryIsCorrectlyRounded) {
  // double's exp is within 1e-16 relative: 2e-7 units at 2^31.
  for (int i = 0; i < 256; ++i) {
    const double high = std::ldexp(std::exp(-i / 16.0), 31);
    const double low = std::ldexp(std::exp(-i / 4096.0), 31);
    if (i == 0) {  // 1.0 is stored as INT32_MAX
      EXPECT_EQ(kQExpHigh[0], 2147483647);
      EXPECT_EQ(kQExpLow[0], 2147483647);
      continue;
    }
    EXPECT_LE(std::abs(kQExpHigh[i] - high), 0.5 + 1e-6) << i;
    EXPECT_LE(std::abs(kQExpLow[i] - low), 0.5 + 1e-6) << i;
  }
}

// Over every argument: the reference's bits, and within 2 units of
// 2^31 exp(-t / 4096): each entry is within 0.5 (entry 0 within 1: INT32_MAX
// for 2^31), their product is then within 1.5 of exact before its own
// rounding of 0.5.
TEST(QSoftmax, TableExpOverItsWholeDomain) {
  double worst = 0;
  for (int32_t t = 0; t < 65536; ++t) {
    const int32_t e = q_exp_neg_q4_12(t);
    ASSERT_EQ(e, reference_exp(t)) << t;
    const double error = std::abs(e - std::ldexp(std::exp(-t / 4096.0), 31));
    ASSERT_LE(error, 2.0) << t;
    worst = std::max(worst, error);
  }
  EXPECT_EQ(q_exp_neg_q4_12(65536), 0);
  EXPECT_EQ(q_exp_neg_q4_12(std::numeric_limits<int32_t>::max()), 0);
  EXPECT_EQ(q_exp_neg_q4_12(-5), q_exp_neg_q4_12(0));
  EXPECT_EQ(q_exp_neg_q4_12(0), 2147483646);
  qref::report("exp_worst_error_q31_units", worst);
}

// The float softmax of the dequantized row, masked keys excluded; a fully
// masked row is uniform, as the float graph's (mask - 1) * 1e9 bias makes it.
template <class T>
std::vector<double> float_row(const std::vector<T>& x, const std::vector<uint8_t>& keep,
                              double scale) {
  bool any = false;
  for (uint8_t k : keep) any |= k != 0;
  if (!keep.empty() && !any) return std::vector<double>(x.size(), 1.0 / x.size());
  auto kept = [&](size_t i) { return keep.empty() || keep[i] != 0; };
  double max = -1e300;
  for (size_t i = 0; i < x.size(); ++i) max = kept(i) ? std::max(max, x[i] * scale) : max;
  double sum = 0;
  std::vector<double> p(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    p[i] = kept(i) ? std::exp(x[i] * scale - max) : 0.0;
    sum += p[i];
  }
  for (double& v : p) v /= sum;
  return p;
}

// Against float, |y / 32767 - p| <= 8e-4: the argument t is within 1.5 units
// of 4096 d s (double rounding of the multiplier), a relative error of the
// exp of at most 1.5 / 4096 = 3.7e-4, on numerator and sum: 7.3e-4 of p <= 1;
// the output's rounding adds 1 / 32767 = 3e-5 (double), the table 1e-9.
constexpr double kFloatBound = 8e-4;

template <class T>
void check_random_rows(uint32_t seed) {
  std::mt19937 rng(seed);
  double worst = 0;
  for (int64_t n : {0, 1, 2, 3, 7, 16, 19, 64, 128, 1000}) {
    for (int variant = 0; variant < 12; ++variant) {
      std::uniform_int_distribution<int32_t> value(-kQMax<T>, kQMax<T>);
      const double range = 1.0 + variant * 3.0;  // logits up to +-34
      const double scale = range / kQMax<T>;
      const QSoftmax p = q_softmax_params(scale);
      std::vector<T> x(static_cast<size_t>(n));
      for (T& v : x) v = static_cast<T>(value(rng));
      std::vector<uint8_t> keep;
      if (variant % 3 != 0) {
        for (int64_t i = 0; i < n; ++i) keep.push_back(variant % 3 == 2 ? 0 : rng() % 3 != 0);
      }
      std::vector<int16_t> y(static_cast<size_t>(n) + 1, 777);
      q_softmax(1, n, x.data(), keep.empty() ? nullptr : keep.data(), 0, p, y.data());
      ASSERT_EQ(y[static_cast<size_t>(n)], 777) << "wrote past the row";
      y.pop_back();
      ASSERT_EQ(y, reference_row(x, keep, p)) << "n " << n << " variant " << variant;
      const std::vector<double> f = float_row(x, keep, scale);
      int64_t total = 0;
      for (size_t i = 0; i < y.size(); ++i) {
        const double error = std::abs(y[i] / 32767.0 - f[i]);
        ASSERT_LE(error, kFloatBound) << "n " << n << " variant " << variant << " i " << i;
        worst = std::max(worst, error);
        total += y[i];
      }
      ASSERT_LE(total, 32767 + n);
    }
  }
  qref::report("softmax_worst_error_vs_float", worst);
}

TEST(QSoftmax, Int16RowsMatchTheReferenceAndFloat) { check_random_rows<int16_t>(31); }
TEST(QSoftmax, Int8RowsMatchTheReferenceAndFloat) { check_random_rows<int8_t>(32); }

TEST(QSoftmax, MaskedKeysGetZeroAndAFullyMaskedRowIsUniform) {
  const QSoftmax p = q_softmax_params(0.01);
  const int16_t x[2][4] = {{100, 2000, -3000, 500}, {5, 6, 7, 8}};
  const uint8_t mask[2][4] = {{1, 0, 1, 1}, {0, 0, 0, 0}};
  int16_t y[2][4];
  q_softmax(2, 4, &x[0][0], &mask[0][0], 4, p, &y[0][0]);
  EXPECT_EQ(y[0][1], 0);
  EXPECT_GT(y[0][3], y[0][0]);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(y[1][i], 8192) << i;  // 32767 / 4, rounded
  // One key: 1.0.
  int16_t one = 0;
  q_softmax<int16_t>(1, 1, &x[0][1], nullptr, 0, p, &one);
  EXPECT_EQ(one, 32767);
  // Mask row stride 0: one mask for every row.
  int16_t z[2][4];
  q_softmax(2, 4, &x[0][0], &mask[0][0], 0, p, &z[0][0]);
  EXPECT_EQ(z[1][1], 0);
  EXPECT_EQ(z[1][0] + z[1][2] + z[1][3], 32767);
}

// The longest axis: the sum needs the largest normalisation shift.
TEST(QSoftmax, LongestAxisStaysWithinTheShifts) {
  const int64_t n = kQSoftmaxMaxAxis;
  std::vector<int16_t> x(static_cast<size_t>(n), 1234);
  x[7] = 32767;
  const QSoftmax p = q_softmax_params(1.0 / 32767);  // logits in [-1, 1]
  std::vector<int16_t> y(x.size());
  q_softmax<int16_t>(1, n, x.data(), nullptr, 0, p, y.data());
  EXPECT_EQ(y, reference_row(x, {}, p));
  const std::vector<double> f = float_row<int16_t>(x, {}, 1.0 / 32767);
  EXPECT_NEAR(y[7] / 32767.0, f[7], kFloatBound);
  EXPECT_NEAR(y[0] / 32767.0, f[0], kFloatBound);
}

}  // namespace
}  // namespace i2x::kernels
