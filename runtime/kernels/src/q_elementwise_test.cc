// Integer Add / Sub / Mul with requantization on seeded random broadcasts
// against the int64 reference and within a bound of the real result; the
// rescaling Concat operand; and gather / strided copy / concat for int8 and
// int16 (the dtype-generic data movement the fixed-point model uses).
#include "i2x/kernels/q_elementwise.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <random>
#include <vector>

#include "i2x/kernels/copy.h"
#include "i2x/kernels/gather.h"
#include "q_reference_for_test.h"

namespace i2x::kernels {
namespace {

// [rows, cols] op [rows, cols], [1, cols] (a bias row) or [rows, 1].
BroadcastShape walk(int64_t rows, int64_t cols, int b_kind) {
  BroadcastShape s;
  s.rank = 2;
  s.dims[0] = rows;
  s.dims[1] = cols;
  s.strides[0][0] = cols;
  s.strides[0][1] = 1;
  s.strides[1][0] = b_kind == 1 ? 0 : (b_kind == 2 ? 1 : cols);
  s.strides[1][1] = b_kind == 2 ? 0 : 1;
  return s;
}

template <class TA, class TB, class TY>
void check_add(uint32_t seed, bool subtract) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int32_t> va(-kQMax<TA>, kQMax<TA>), vb(-kQMax<TB>, kQMax<TB>);
  std::uniform_real_distribution<double> log_scale(-4.0, 0.0);
  double worst = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const int64_t rows = trial % 7, cols = 1 + trial % 19;
    const int b_kind = trial % 3;
    const double sa = std::pow(10.0, log_scale(rng)), sb = std::pow(10.0, log_scale(rng));
    const double sy = (sa * kQMax<TA> + sb * kQMax<TB>) / kQMax<TY> * (trial % 2 ? 0.5 : 1.0);
    const QAdd p = q_add_params<TA, TB>(sa, sb, sy, subtract);
    std::vector<TA> a(static_cast<size_t>(rows * cols));
    std::vector<TB> b(static_cast<size_t>(b_kind == 0 ? rows * cols : (b_kind == 1 ? cols : rows)));
    for (TA& v : a) v = static_cast<TA>(va(rng));
    for (TB& v : b) v = static_cast<TB>(vb(rng));
    std::vector<TY> y(a.size());
    const BroadcastShape s = walk(rows, cols, b_kind);
    q_add(s, a.data(), b.data(), p, y.data());
    for (int64_t r = 0; r < rows; ++r) {
      for (int64_t c = 0; c < cols; ++c) {
        const int32_t x = a[static_cast<size_t>(r * cols + c)];
        const int32_t z = b[static_cast<size_t>(r * s.strides[1][0] + c * s.strides[1][1])];
        const int32_t ta =
            qref::mbqm(qref::shl_saturated(x, p.left_shift), p.a.multiplier, p.a.shift);
        const int32_t tb =
            qref::mbqm(qref::shl_saturated(z, p.left_shift), p.b.multiplier, p.b.shift);
        const int64_t want = qref::sat(
            qref::mbqm(static_cast<int32_t>(int64_t{ta} + tb), p.out.multiplier, p.out.shift),
            kQMax<TY>);
        const TY got = y[static_cast<size_t>(r * cols + c)];
        ASSERT_EQ(got, want) << trial << " at " << r << "," << c;
        // Each operand's term is exact to 2^-(L-1) units; the output's
        // double rounding is within 1 unit: 1 + 2^-14.
        const double real = (x * sa + (subtract ? -z : z) * sb) / sy;
        const double error = std::abs(got - std::fmax(-kQMax<TY>, std::fmin(kQMax<TY>, real)));
        ASSERT_LE(error, 1.0 + 1.0 / 16384) << trial;
        worst = std::max(worst, error);
      }
    }
  }
  qref::report("add_worst_error_units", worst);
}

TEST(QElementwise, AddInt8MatchesTheReference) { check_add<int8_t, int8_t, int8_t>(61, false); }
TEST(QElementwise, AddInt16AndInt8MatchesTheReference) {
  check_add<int16_t, int8_t, int16_t>(62, false);
}
TEST(QElementwise, SubInt16MatchesTheReference) { check_add<int16_t, int16_t, int16_t>(63, true); }

TEST(QElementwise, MulMatchesTheReferenceAndSaturatesAtBothEnds) {
  std::mt19937 rng(64);
  std::uniform_int_distribution<int32_t> v(-32768, 32767);
  const double sa = 0.001, sb = 0.002, sy = 0.0005;
  const QMul p = q_mul_params(sa, sb, sy);
  std::vector<int16_t> a(500), b(500);
  for (auto& x : a) x = static_cast<int16_t>(v(rng));
  for (auto& x : b) x = static_cast<int16_t>(v(rng));
  a[0] = b[0] = -32768;  // the largest product, 2^30
  a[1] = -32768;
  b[1] = 32767;
  std::vector<int8_t> y(a.size());
  const BroadcastShape s = walk(20, 25, 0);
  q_mul(s, a.data(), b.data(), p, y.data());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(y[i], qref::sat(qref::mbqm(a[i] * b[i], p.out.multiplier, p.out.shift), 127));
  }
  EXPECT_EQ(y[0], 127);
  EXPECT_EQ(y[1], -127);
}

TEST(QElementwise, ConcatOperandIsRescaledIntoItsColumns) {
  const int16_t x[2][3] = {{100, -200, 32767}, {-32767, 5, 6}};
  int8_t y[2][5] = {};
  const QuantizedMultiplier m = quantize_multiplier(0.01);
  q_concat_part(2, 3, 5, 1, &x[0][0], m, &y[0][0]);
  for (int r = 0; r < 2; ++r) {
    EXPECT_EQ(y[r][0], 0);
    EXPECT_EQ(y[r][4], 0);
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(y[r][c + 1], qref::sat(qref::mbqm_small(x[r][c], m.multiplier, m.shift), 127));
    }
  }
  EXPECT_EQ(y[0][3], 127);
  EXPECT_EQ(y[1][1], -127);
}

TEST(QElementwise, GatherCopyAndConcatMoveInt8AndInt16Exactly) {
  const int16_t data[3][2] = {{1, -2}, {32767, -32768}, {7, 8}};
  const int64_t index[4] = {2, -1, 5, 0};  // -1 is the last row; 5 is out of range
  int16_t y[4][2];
  EXPECT_EQ(gather<int16_t>(1, 3, 2, &data[0][0], index, 4, &y[0][0]), 1);
  EXPECT_EQ(y[0][0], 7);
  EXPECT_EQ(y[1][1], 8);
  EXPECT_EQ(y[2][0], 0);
  EXPECT_EQ(y[2][1], 0);
  EXPECT_EQ(y[3][1], -2);
  // Transpose [3, 2] -> [2, 3] by strides.
  BroadcastShape t;
  t.rank = 2;
  t.dims[0] = 2;
  t.dims[1] = 3;
  t.strides[0][0] = 1;
  t.strides[0][1] = 2;
  int16_t tr[2][3];
  strided_copy<int16_t>(t, 0, &data[0][0], &tr[0][0]);
  EXPECT_EQ(tr[1][1], -32768);
  EXPECT_EQ(tr[0][2], 7);
  const int8_t part[2][2] = {{-127, 1}, {2, 127}};
  int8_t row[2][3] = {};
  concat_part<int8_t>(2, 2, 3, 1, &part[0][0], &row[0][0]);
  EXPECT_EQ(row[0][1], -127);
  EXPECT_EQ(row[1][2], 127);
  EXPECT_EQ(row[1][0], 0);
}

}  // namespace
}  // namespace i2x::kernels

namespace i2x::kernels {
namespace {

// The masked mean: against exact rational rounding (half away from zero) of
// the multiplied numerator, every count from 0 (read as 1) to 300, both signs.
TEST(QElementwise, DivideRoundedIsExactIntegerRounding) {
  const QuantizedMultiplier one = quantize_multiplier(1.0);
  std::mt19937 rng(71);
  std::uniform_int_distribution<int32_t> num(-256 * 32767, 256 * 32767);
  for (int32_t d = -1; d <= 300; ++d) {
    for (int i = 0; i < 50; ++i) {
      const int32_t a = num(rng);
      const int64_t dd = d < 1 ? 1 : d;
      // round(a / dd) half away from zero, by long division on the magnitude
      const int64_t mag = (std::llabs(a) * 2 + dd) / (2 * dd);
      EXPECT_EQ(q_divide_rounded_one(a, d, one), a < 0 ? -mag : mag) << a << " / " << d;
    }
  }
  EXPECT_EQ(q_divide_rounded_one(5, 2, one), 3);    // 2.5 -> 3
  EXPECT_EQ(q_divide_rounded_one(-5, 2, one), -3);  // -2.5 -> -3
  EXPECT_EQ(q_divide_rounded_one(7, 0, one), 7);    // a zero count reads as 1
  // Saturation of the int16 result at both ends.
  BroadcastShape s;
  s.rank = 1;
  s.dims[0] = 2;
  s.strides[0][0] = 1;
  s.strides[1][0] = 0;
  const int32_t a[2] = {100000, -100000};
  const int32_t b[1] = {1};
  int16_t y[2] = {};
  q_divide_rounded(s, a, b, one, y);
  EXPECT_EQ(y[0], 32767);
  EXPECT_EQ(y[1], -32767);
}

}  // namespace
}  // namespace i2x::kernels
