// The integer GEMM against a reference triple loop in the test (int64 sums,
// the floor-division requantization), on seeded random shapes with tails
// and zero-size axes, strides beyond the row length, every epilogue, per
// channel and per tensor, int8 and int16 activations, and at the extremes
// where the int32 sum is at its largest.
#include "i2x/kernels/q_gemm.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "q_reference_for_test.h"

namespace i2x::kernels {
namespace {

struct Problem {
  int64_t m, n, k, lda, ldb, ldc;
};

template <class TA, class TC>
struct GemmCase {
  Problem p;
  std::vector<TA> a;
  std::vector<int8_t> b;
  std::vector<int32_t> bias;
  std::vector<QuantizedMultiplier> requant;
  QGemmEpilogue e;

  // The reference: one output from the definitions written out.
  int64_t reference(int64_t i, int64_t j) const {
    int64_t sum = 0;
    for (int64_t q = 0; q < p.k; ++q) sum += int64_t{a[i * p.lda + q]} * b[q * p.ldb + j];
    if (e.bias != nullptr) sum += e.bias[i * e.bias_row_stride + j * e.bias_column_stride];
    int64_t acc = qref::sat(sum, qref::kInt32Max);
    if (e.activation == Activation::kLeakyRelu && acc < 0) {
      acc = qref::mbqm(static_cast<int32_t>(acc), e.alpha.multiplier, e.alpha.shift);
    }
    const QuantizedMultiplier& m = e.requant[j * e.requant_stride];
    int64_t y = qref::mbqm(static_cast<int32_t>(acc), m.multiplier, m.shift);
    if (e.activation == Activation::kRelu) y = y < 0 ? 0 : y;
    return qref::sat(y, kQMax<TC>);
  }

  void check() const {
    std::vector<TC> c(static_cast<size_t>(p.m * p.ldc + 1), TC{99});
    q_gemm(p.m, p.n, p.k, a.data(), p.lda, b.data(), p.ldb, c.data(), p.ldc, e);
    for (int64_t i = 0; i < p.m; ++i) {
      for (int64_t j = 0; j < p.ldc; ++j) {
        const TC got = c[static_cast<size_t>(i * p.ldc + j)];
        if (j >= p.n) {
          ASSERT_EQ(got, TC{99}) << "wrote outside C at " << i << "," << j;
          continue;
        }
        ASSERT_EQ(got, reference(i, j))
            << "at " << i << "," << j << " of " << p.m << "x" << p.n << "x" << p.k;
      }
    }
  }
};

template <class TA, class TC>
GemmCase<TA, TC> random_case(std::mt19937* rng, const Problem& p, int variant) {
  GemmCase<TA, TC> c;
  c.p = p;
  std::uniform_int_distribution<int32_t> av(-kQMax<TA>, kQMax<TA>);
  std::uniform_int_distribution<int32_t> wv(-127, 127);
  c.a.resize(static_cast<size_t>(std::max<int64_t>(p.m * p.lda, 1)));
  for (TA& x : c.a) x = static_cast<TA>(av(*rng));
  c.b.resize(static_cast<size_t>(std::max<int64_t>(p.k * p.ldb, 1)));
  for (int8_t& x : c.b) x = static_cast<int8_t>(wv(*rng));
  // Per-channel scales as calibration gives them: the sum's scale over the output's.
  std::uniform_real_distribution<double> ratio(0.2, 5.0);
  const double typical = std::sqrt(static_cast<double>(std::max<int64_t>(p.k, 1))) * kQMax<TA> *
                         127.0 / kQMax<TC> / 3.0;
  for (int64_t j = 0; j < std::max<int64_t>(p.n, 1); ++j) {
    c.requant.push_back(quantize_multiplier(ratio(*rng) / typical));
  }
  c.e.requant = c.requant.data();
  c.e.requant_stride = variant % 4 == 3 ? 0 : 1;  // per tensor every fourth
  std::uniform_int_distribution<int32_t> bv(-(1 << 20), 1 << 20);
  const int bias_kind = variant % 3;  // none, per column, a full [M, N] matrix
  if (bias_kind == 1) {
    c.bias.resize(static_cast<size_t>(std::max<int64_t>(p.n, 1)));
    c.e.bias_row_stride = 0;
    c.e.bias_column_stride = 1;
  } else if (bias_kind == 2) {
    c.bias.resize(static_cast<size_t>(std::max<int64_t>(p.m * p.n, 1)));
    c.e.bias_row_stride = p.n;
    c.e.bias_column_stride = 1;
  }
  for (int32_t& x : c.bias) x = bv(*rng);
  c.e.bias = c.bias.empty() ? nullptr : c.bias.data();
  const Activation kinds[] = {Activation::kNone, Activation::kRelu, Activation::kLeakyRelu};
  c.e.activation = kinds[(variant / 3) % 3];
  c.e.alpha = quantize_multiplier(0.2);
  return c;
}

template <class TA, class TC>
void check_random_shapes(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int64_t> dim(1, 40);
  std::vector<Problem> problems = {
      {0, 5, 3, 3, 5, 5},      {4, 0, 3, 3, 1, 1},      {3, 4, 0, 1, 4, 4},    {1, 1, 1, 1, 1, 1},
      {7, 17, 64, 64, 17, 17}, {6, 64, 64, 70, 80, 66}, {5, 3, 192, 200, 3, 3}};
  for (int i = 0; i < 60; ++i) {
    const int64_t m = dim(rng), n = dim(rng), k = dim(rng) * (i % 5 == 0 ? 5 : 1);
    problems.push_back({m, n, k, k + i % 3, n + i % 4, n + i % 2});
  }
  int variant = 0;
  for (const Problem& p : problems) {
    for (int v = 0; v < 4; ++v) random_case<TA, TC>(&rng, p, variant++).check();
  }
}

TEST(QGemm, Int8ByInt8ToInt8MatchesTheReference) { check_random_shapes<int8_t, int8_t>(21); }
TEST(QGemm, Int8ByInt8ToInt16MatchesTheReference) { check_random_shapes<int8_t, int16_t>(22); }
TEST(QGemm, Int16ByInt8ToInt16MatchesTheReference) { check_random_shapes<int16_t, int16_t>(23); }
TEST(QGemm, Int16ByInt8ToInt8MatchesTheReference) { check_random_shapes<int16_t, int8_t>(24); }

// The largest sums the int32 accumulator must hold (K = kQGemmMaxK, every
// product at its extreme, the bias pushing further) saturate exactly as the
// reference says, at both ends.
TEST(QGemm, ExtremeSumsAtTheLargestKSaturateAtBothEnds) {
  EXPECT_EQ(kQGemmMaxK<int16_t>, 511);
  EXPECT_EQ(kQGemmMaxK<int8_t>, 131071);
  const int64_t k = kQGemmMaxK<int16_t>;
  GemmCase<int16_t, int16_t> c;
  c.p = {2, 2, k, k, 2, 2};
  c.a.assign(static_cast<size_t>(2 * k), -32768);
  for (int64_t q = 0; q < k; ++q) c.a[static_cast<size_t>(k + q)] = 32767;
  c.b.assign(static_cast<size_t>(2 * k), -128);
  for (int64_t q = 0; q < k; ++q) c.b[static_cast<size_t>(q * 2 + 1)] = 127;
  c.bias = {std::numeric_limits<int32_t>::max(), std::numeric_limits<int32_t>::min()};
  c.requant = {quantize_multiplier(1.0 / 65536), quantize_multiplier(1.0 / 70000)};
  c.e.bias = c.bias.data();
  c.e.bias_column_stride = 1;
  c.e.requant = c.requant.data();
  c.check();
  std::vector<int16_t> y(4);
  q_gemm(2, 2, k, c.a.data(), k, c.b.data(), 2, y.data(), 2, c.e);
  EXPECT_EQ(y[0], 32767);   // (+2^31 - 2^22) + INT32_MAX saturates high
  EXPECT_EQ(y[1], -30678);  // -2^31 + ... (-INT32_MAX saturated) / 70000
  c.e.bias = nullptr;
  c.check();
}

// Beyond kQGemmMaxK the sums leave int32 (the reference accumulates in int64
// then saturates); N across several column blocks and a tail.
TEST(QGemm, SumsBeyondTheLargestKAndWideRowsMatchTheReference) {
  const int64_t k = 2 * kQGemmMaxK<int16_t> + 3;
  const int64_t n = 2 * kQGemmColumnBlock + 5;
  GemmCase<int16_t, int16_t> c;
  c.p = {3, n, k, k, n, n + 1};
  std::mt19937 rng(25);
  std::uniform_int_distribution<int> a16(-32767, 32767), b8(-127, 127);
  c.a.resize(static_cast<size_t>(3 * k));
  for (size_t q = 0; q < c.a.size(); ++q)
    c.a[q] = static_cast<int16_t>(q < static_cast<size_t>(k) ? 32767 : a16(rng));
  c.b.resize(static_cast<size_t>(k * n));
  for (size_t q = 0; q < c.b.size(); ++q)
    c.b[q] = static_cast<int8_t>(q % static_cast<size_t>(n) == 0 ? 127 : b8(rng));
  c.requant.assign(static_cast<size_t>(n), quantize_multiplier(1.0 / 65536));
  c.e.requant = c.requant.data();
  c.e.requant_stride = 1;
  c.check();  // row 0, column 0: 32767 * 127 * k > INT32_MAX, saturated as the reference
}

}  // namespace
}  // namespace i2x::kernels
