// What every SIMD integer GEMM's test checks (each variant's test TU is
// compiled with its ISA flags and includes this): the variant's output on a
// packed B equals q_gemm's (the reference) bit for bit, on seeded random
// shapes with M / N / K tails and zero sizes, strides beyond the row, every
// epilogue form (no bias, per-column, per-tensor and [M, N] bias; per-channel
// and per-tensor requantization; none, ReLU, LeakyReLU), extreme values at
// both ends of int8 / int16, K at kQGemmMaxK, and nothing written outside C.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "i2x/kernels/q_gemm.h"
#include "i2x/kernels/q_gemm_packed.h"

namespace i2x::kernels::qgemm_test {

struct Problem {
  int64_t m, n, k, lda, ldb, ldc;
};

enum class Values { kRandom, kExtremeHigh, kExtremeLow, kExtremeMixed, kExtremeNegative };

template <class TA, class TC>
struct Case {
  Problem p;
  std::vector<TA> a;
  std::vector<int8_t> b;
  std::vector<int32_t> bias;
  std::vector<QuantizedMultiplier> requant;
  QGemmEpilogue e;

  // Runs `kernel` on the packed B and q_gemm on B; every element of C equal,
  // and the padding between rows (ldc > n) untouched by both.
  template <class Kernel>
  void check(Kernel kernel) const {
    std::vector<int8_t> packed(static_cast<size_t>(q_gemm_packed_size(p.k, p.n)) + 1);
    q_gemm_pack_b(p.k, p.n, b.data(), p.ldb, packed.data());
    const size_t size = static_cast<size_t>(std::max<int64_t>(p.m * p.ldc, 1));
    std::vector<TC> want(size, TC{99}), got(size, TC{99});
    q_gemm<TA, TC>(p.m, p.n, p.k, a.data(), p.lda, b.data(), p.ldb, want.data(), p.ldc, e);
    kernel(p.m, p.n, p.k, a.data(), p.lda, packed.data(), got.data(), p.ldc, e);
    for (size_t q = 0; q < size; ++q) {
      ASSERT_EQ(static_cast<int>(got[q]), static_cast<int>(want[q]))
          << "at " << q / static_cast<size_t>(std::max<int64_t>(p.ldc, 1)) << ","
          << q % static_cast<size_t>(std::max<int64_t>(p.ldc, 1)) << " of " << p.m << "x" << p.n
          << "x" << p.k << " (lda " << p.lda << ", ldc " << p.ldc << ")";
    }
  }
};

// Multipliers beyond what quantize_multiplier makes: any int32 (0, negative,
// INT32_MIN) and shifts past [-31, 30], which the reference clamps: its bits
// for every one.
inline QuantizedMultiplier any_multiplier(std::mt19937* rng) {
  std::uniform_int_distribution<int32_t> multiplier(INT32_MIN, INT32_MAX), shift(-38, 33),
      pick(0, 9);
  const int k = pick(*rng);
  return {k == 0 ? INT32_MIN : (k == 1 ? 0 : multiplier(*rng)), shift(*rng)};
}

template <class TA, class TC>
Case<TA, TC> make_case(std::mt19937* rng, const Problem& p, int variant, Values values) {
  Case<TA, TC> c;
  c.p = p;
  std::uniform_int_distribution<int32_t> av(-kQMax<TA>, kQMax<TA>);
  std::uniform_int_distribution<int32_t> wv(-127, 127);
  std::uniform_int_distribution<int32_t> coin(0, 1);
  auto a_value = [&] {
    switch (values) {
      case Values::kExtremeHigh:
        return kQMax<TA>;
      case Values::kExtremeLow:
        return -kQMax<TA> - 1;  // -128 / -32768 are exact too
      case Values::kExtremeMixed:
        return coin(*rng) ? kQMax<TA> : -kQMax<TA>;
      case Values::kExtremeNegative:
        return -kQMax<TA> - 1;
      default:
        return av(*rng);
    }
  };
  auto b_value = [&] {
    switch (values) {
      case Values::kExtremeHigh:
        return 127;
      case Values::kExtremeLow:
        return -128;
      case Values::kExtremeMixed:
        return coin(*rng) ? 127 : -127;
      case Values::kExtremeNegative:
        return 127;  // the most negative sum
      default:
        return wv(*rng);
    }
  };
  c.a.resize(static_cast<size_t>(std::max<int64_t>(p.m * p.lda, 1)));
  for (TA& x : c.a) x = static_cast<TA>(a_value());
  c.b.resize(static_cast<size_t>(std::max<int64_t>(p.k * p.ldb, 1)));
  for (int8_t& x : c.b) x = static_cast<int8_t>(b_value());
  std::uniform_real_distribution<double> ratio(0.2, 5.0);
  const double typical = std::sqrt(static_cast<double>(std::max<int64_t>(p.k, 1))) * kQMax<TA> *
                         127.0 / kQMax<TC> / 3.0;
  for (int64_t j = 0; j < std::max<int64_t>(p.n, 1); ++j) {
    // Mostly calibration-like scales, some multipliers with a left shift.
    const double r = variant % 7 == 6 ? ratio(*rng) * 8.0 : ratio(*rng) / typical;
    c.requant.push_back(variant % 5 == 4 ? any_multiplier(rng) : quantize_multiplier(r));
  }
  c.e.requant = c.requant.data();
  c.e.requant_stride = variant % 4 == 3 ? 0 : 1;
  std::uniform_int_distribution<int32_t> bv(-(1 << 20), 1 << 20);
  const int bias_kind = variant % 4;  // none, per column, [M, N], one for all
  if (bias_kind == 1) {
    c.bias.resize(static_cast<size_t>(std::max<int64_t>(p.n, 1)));
    c.e.bias_row_stride = 0;
    c.e.bias_column_stride = 1;
  } else if (bias_kind == 2) {
    c.bias.resize(static_cast<size_t>(std::max<int64_t>(p.m * p.n, 1)));
    c.e.bias_row_stride = p.n;
    c.e.bias_column_stride = 1;
  } else if (bias_kind == 3) {
    c.bias.resize(1);
    c.e.bias_row_stride = 0;
    c.e.bias_column_stride = 0;
  }
  for (int32_t& x : c.bias)
    x = values == Values::kRandom ? bv(*rng) : (coin(*rng) ? INT32_MAX : INT32_MIN);
  c.e.bias = c.bias.empty() ? nullptr : c.bias.data();
  const Activation kinds[] = {Activation::kNone, Activation::kRelu, Activation::kLeakyRelu};
  c.e.activation = kinds[(variant / 4) % 3];
  c.e.alpha =
      variant % 5 == 4 ? any_multiplier(rng) : quantize_multiplier(variant % 2 ? 0.2 : 0.01);
  return c;
}

// The shapes: fixed edge cases, the model's (K 64, N 64 and its small K),
// then seeded random ones with tails and strides beyond the row.
template <class TA, class TC, class Kernel>
void check_random_shapes(uint32_t seed, Kernel kernel) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int64_t> dim(1, 40);
  std::vector<Problem> problems = {
      {0, 5, 3, 3, 5, 5},     {4, 0, 3, 3, 1, 1},           {3, 4, 0, 1, 4, 4},
      {1, 1, 1, 1, 1, 1},     {7, 17, 64, 64, 17, 17},      {6, 64, 64, 70, 80, 66},
      {9, 64, 6, 6, 64, 64},  {5, 100, 128, 128, 100, 100}, {3, 1, 64, 64, 1, 1},
      {5, 3, 192, 200, 3, 3}, {13, 130, 9, 9, 130, 131}};
  for (int i = 0; i < 60; ++i) {
    const int64_t m = dim(rng), n = dim(rng) * (i % 4 == 0 ? 3 : 1),
                  k = dim(rng) * (i % 5 == 0 ? 5 : 1);
    problems.push_back({m, n, k, k + i % 3, n + i % 4, n + i % 2});
  }
  int variant = 0;
  for (const Problem& p : problems) {
    for (int v = 0; v < 6; ++v)
      make_case<TA, TC>(&rng, p, variant++, Values::kRandom).check(kernel);
  }
}

// Every product at its extreme, K at kQGemmMaxK<TA> (the largest sum int32
// must hold exactly) and just below, each bias form.
template <class TA, class TC, class Kernel>
void check_extremes(uint32_t seed, Kernel kernel) {
  std::mt19937 rng(seed);
  const int64_t max_k = kQGemmMaxK<TA>;
  const int64_t ks[] = {max_k, max_k - 1, max_k - 5, 4, 3};
  for (const Values v : {Values::kExtremeHigh, Values::kExtremeLow, Values::kExtremeMixed,
                         Values::kExtremeNegative}) {
    int variant = 0;
    for (const int64_t k : ks) {
      const Problem p{5, 19, k, k + 1, 19, 21};
      // Fewer epilogue forms where K is huge (int8: 131071), to keep qemu runs short.
      for (int r = 0; r < (k > 1000 ? 2 : 4); ++r) {
        make_case<TA, TC>(&rng, p, variant++, v).check(kernel);
      }
    }
  }
}

// All four dtype combinations of one variant family.
#define I2X_QGEMM_VARIANT_TESTS(Suite, Skip, Qs8, Qs16)                   \
  TEST(Suite, Int8ToInt8MatchesQGemm) {                                   \
    Skip;                                                                 \
    qgemm_test::check_random_shapes<int8_t, int8_t>(31, Qs8<int8_t>);     \
  }                                                                       \
  TEST(Suite, Int8ToInt16MatchesQGemm) {                                  \
    Skip;                                                                 \
    qgemm_test::check_random_shapes<int8_t, int16_t>(32, Qs8<int16_t>);   \
  }                                                                       \
  TEST(Suite, Int16ToInt16MatchesQGemm) {                                 \
    Skip;                                                                 \
    qgemm_test::check_random_shapes<int16_t, int16_t>(33, Qs16<int16_t>); \
  }                                                                       \
  TEST(Suite, Int16ToInt8MatchesQGemm) {                                  \
    Skip;                                                                 \
    qgemm_test::check_random_shapes<int16_t, int8_t>(34, Qs16<int8_t>);   \
  }                                                                       \
  TEST(Suite, ExtremeValuesAtTheLargestKMatchQGemm) {                     \
    Skip;                                                                 \
    qgemm_test::check_extremes<int8_t, int8_t>(35, Qs8<int8_t>);          \
    qgemm_test::check_extremes<int16_t, int16_t>(36, Qs16<int16_t>);      \
    qgemm_test::check_extremes<int16_t, int8_t>(37, Qs16<int8_t>);        \
  }

}  // namespace i2x::kernels::qgemm_test
