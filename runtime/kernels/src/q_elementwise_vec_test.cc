// q_elementwise_vec.h against the scalar references: q_add_vec, q_mul_vec,
// q_leaky_relu_vec and q_rescale_vec give the reference's bytes on seeded
// random walks (rank 0 to 3, inner strides 0, 1 and others, rows with tails
// and zero-size dimensions), extreme values and multipliers both realistic
// and arbitrary.
#include "i2x/kernels/q_elementwise_vec.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <random>
#include <vector>

namespace i2x::kernels {
namespace {

template <class T>
std::vector<T> random_values(std::mt19937* rng, int64_t n) {
  std::uniform_int_distribution<int32_t> any(std::numeric_limits<T>::min(),
                                             std::numeric_limits<T>::max());
  std::vector<T> v(static_cast<size_t>(n));
  for (auto& x : v) {
    const uint32_t kind = (*rng)() % 6;
    x = kind == 0 ? std::numeric_limits<T>::min()
                  : (kind == 1 ? std::numeric_limits<T>::max() : static_cast<T>(any(*rng)));
  }
  return v;
}

QuantizedMultiplier random_multiplier(std::mt19937* rng) {
  if ((*rng)() % 4 == 0) {
    std::uniform_int_distribution<int32_t> shift(-31, 30);
    return {static_cast<int32_t>((*rng)()), shift(*rng)};
  }
  const double sign = (*rng)() % 5 == 0 ? -1.0 : 1.0;
  return quantize_multiplier(sign *
                             std::exp2(std::uniform_real_distribution<double>(-20, 8)(*rng)));
}

// A random walk of rank 0 to 3 over two operands; returns the output size and
// each operand's extent (the elements it must hold).
struct Walk {
  BroadcastShape s;
  int64_t out = 1, extent[2] = {1, 1};
};

Walk random_walk(std::mt19937* rng) {
  Walk w;
  w.s.rank = static_cast<int>((*rng)() % 4);
  std::uniform_int_distribution<int64_t> dim(0, 40);
  for (int d = 0; d < w.s.rank; ++d) {
    w.s.dims[d] = (*rng)() % 10 == 0 ? 0 : (d == w.s.rank - 1 ? dim(*rng) : dim(*rng) % 5 + 1);
  }
  for (int o = 0; o < 2; ++o) {
    int64_t stride = 1;
    for (int d = w.s.rank - 1; d >= 0; --d) {
      const uint32_t kind = (*rng)() % 5;  // broadcast, contiguous, or strided by 3
      const int64_t step = kind == 0 ? 0 : (kind == 4 ? 3 : 1);
      w.s.strides[o][d] = step * stride;
      stride *= (step == 0 ? 1 : step) * (w.s.dims[d] == 0 ? 1 : w.s.dims[d]);
    }
    w.extent[o] = stride;
  }
  for (int d = 0; d < w.s.rank; ++d) w.out *= w.s.dims[d];
  return w;
}

template <class TA, class TB, class TY>
void check_binary(uint32_t seed) {
  std::mt19937 rng(seed);
  for (int i = 0; i < 400; ++i) {
    const Walk w = random_walk(&rng);
    const std::vector<TA> a = random_values<TA>(&rng, w.extent[0]);
    const std::vector<TB> b = random_values<TB>(&rng, w.extent[1]);
    QAdd add = q_add_params<TA, TB>(std::exp2(-(int)(rng() % 16)), std::exp2(-(int)(rng() % 16)),
                                    std::exp2(-(int)(rng() % 16)), rng() % 2 == 0);
    if (rng() % 3 == 0) {
      add = {static_cast<int32_t>(rng() % 32), random_multiplier(&rng), random_multiplier(&rng),
             random_multiplier(&rng)};
    }
    std::vector<TY> want(static_cast<size_t>(w.out) + 1, TY{1}), got = want;
    q_add(w.s, a.data(), b.data(), add, want.data());
    q_add_vec(w.s, a.data(), b.data(), add, got.data());
    ASSERT_EQ(got, want) << "add, case " << i;
    const QMul mul{random_multiplier(&rng)};
    std::fill(want.begin(), want.end(), TY{1});  // unequal sentinels: an unwritten
    std::fill(got.begin(), got.end(), TY{2});    // element shows
    q_mul(w.s, a.data(), b.data(), mul, want.data());
    q_mul_vec(w.s, a.data(), b.data(), mul, got.data());
    const auto out = static_cast<ptrdiff_t>(w.out);
    ASSERT_TRUE(std::equal(got.begin(), got.begin() + out, want.begin())) << "mul, case " << i;
    ASSERT_EQ(got[static_cast<size_t>(out)], TY{2}) << "mul wrote past the end, case " << i;
  }
}

TEST(QElementwiseVec, AddAndMulMatchTheReference) {
  check_binary<int8_t, int8_t, int8_t>(1);
  check_binary<int16_t, int16_t, int16_t>(2);
  check_binary<int8_t, int16_t, int16_t>(3);
  check_binary<int16_t, int8_t, int16_t>(4);
  check_binary<int16_t, int16_t, int8_t>(5);
}

TEST(QElementwiseVec, MaskMulMatchesTheReference) {
  check_binary<int16_t, uint8_t, int16_t>(6);
  check_binary<int8_t, uint8_t, int8_t>(7);
}

template <class TIn, class TOut>
void check_unary(uint32_t seed) {
  std::mt19937 rng(seed);
  for (int i = 0; i < 300; ++i) {
    const int64_t n = static_cast<int64_t>(rng() % 100);
    const std::vector<TIn> x = random_values<TIn>(&rng, n);
    QLeakyRelu p = q_leaky_relu_params(std::exp2(-(int)(rng() % 12)), std::exp2(-(int)(rng() % 12)),
                                       rng() % 2 == 0 ? 0.0 : 0.1);
    if (rng() % 3 == 0) p = {random_multiplier(&rng), random_multiplier(&rng)};
    std::vector<TOut> want(static_cast<size_t>(n) + 1, TOut{1}), got = want;
    q_leaky_relu(n, x.data(), p, want.data());
    q_leaky_relu_vec(n, x.data(), p, got.data());
    ASSERT_EQ(got, want) << "leaky relu, case " << i;
    const QuantizedMultiplier m = random_multiplier(&rng);
    q_rescale(n, x.data(), m, want.data());
    q_rescale_vec(n, x.data(), m, got.data());
    ASSERT_EQ(got, want) << "rescale, case " << i;
  }
}

TEST(QElementwiseVec, LeakyReluAndRescaleMatchTheReference) {
  check_unary<int8_t, int8_t>(8);
  check_unary<int16_t, int16_t>(9);
  check_unary<int16_t, int8_t>(10);
  check_unary<int8_t, int16_t>(11);
}

// The input boundary: every float class (NaN, +-inf, subnormals, ties at
// k + 0.5, the saturation edges at +-(max + 0.5) and their neighbours) and
// sizes with tails: the reference's codes and its saturation count.
template <class T>
void check_quantize(uint32_t seed) {
  std::mt19937 rng(seed);
  const float lim = static_cast<float>(kQMax<T>) + 0.5f;
  const float specials[] = {0.0f,
                            -0.0f,
                            std::numeric_limits<float>::quiet_NaN(),
                            -std::numeric_limits<float>::quiet_NaN(),
                            std::numeric_limits<float>::infinity(),
                            -std::numeric_limits<float>::infinity(),
                            std::numeric_limits<float>::denorm_min(),
                            -std::numeric_limits<float>::min(),
                            std::numeric_limits<float>::max(),
                            lim,
                            -lim,
                            std::nextafter(lim, 0.0f),
                            std::nextafter(-lim, 0.0f),
                            std::nextafter(lim, 1e9f),
                            0.5f,
                            -0.5f,
                            1.5f,
                            -2.5f,
                            126.5f,
                            -32766.5f};
  for (int i = 0; i < 300; ++i) {
    const int64_t n = static_cast<int64_t>(rng() % 90);
    const float inv =
        i % 3 == 0 ? 1.0f : std::ldexp(1.0f + (rng() % 1000) / 999.0f, rng() % 16 - 6);
    std::vector<float> x(static_cast<size_t>(n));
    for (auto& v : x) {
      const uint32_t kind = rng() % 4;
      v = kind == 0   ? specials[rng() % std::size(specials)]
          : kind == 1 ? static_cast<float>(static_cast<int32_t>(rng() % 70000) - 35000) * 0.5f / inv
                      : std::uniform_real_distribution<float>(-1.3f * lim, 1.3f * lim)(rng) / inv;
    }
    std::vector<T> want(static_cast<size_t>(n) + 1, T{1}), got(want.size(), T{2});
    const int64_t want_count = q_quantize(n, x.data(), inv, want.data());
    const int64_t got_count = q_quantize_vec(n, x.data(), inv, got.data());
    ASSERT_EQ(got_count, want_count) << "case " << i;
    ASSERT_TRUE(std::equal(got.begin(), got.begin() + n, want.begin())) << "case " << i;
    ASSERT_EQ(got[static_cast<size_t>(n)], T{2}) << "wrote past the end, case " << i;
  }
}

TEST(QElementwiseVec, QuantizeMatchesTheReference) {
  check_quantize<int8_t>(12);
  check_quantize<int16_t>(13);
}

// Every part width (1 to beyond the lanes), outer 0 / 1 / many, any column.
template <class TIn, class TOut>
void check_concat(uint32_t seed) {
  std::mt19937 rng(seed);
  for (int i = 0; i < 300; ++i) {
    const int64_t outer = i % 7 == 0 ? static_cast<int64_t>(i % 2) : 1 + rng() % 60;
    const int64_t part = 1 + rng() % 40;
    const int64_t column = rng() % 4;
    const int64_t row = part + column + rng() % 3;
    const std::vector<TIn> x = random_values<TIn>(&rng, outer * part);
    const QuantizedMultiplier m =
        rng() % 5 == 0 ? QuantizedMultiplier{1073741824, 1} : random_multiplier(&rng);
    std::vector<TOut> want(static_cast<size_t>(outer * row) + 1, TOut{1});
    std::vector<TOut> got(want.size(), TOut{2});
    for (int64_t o = 0; o < outer; ++o) {  // the columns the part does not own: as the sentinels
      for (int64_t c = 0; c < row; ++c) {
        if (c < column || c >= column + part) got[o * row + c] = want[o * row + c];
      }
    }
    got.back() = want.back();
    q_concat_part(outer, part, row, column, x.data(), m, want.data());
    q_concat_part_vec(outer, part, row, column, x.data(), m, got.data());
    ASSERT_EQ(got, want) << "concat part, case " << i << " (outer " << outer << ", part " << part
                         << ")";
  }
}

TEST(QElementwiseVec, ConcatPartMatchesTheReference) {
  check_concat<int8_t, int8_t>(12);
  check_concat<int16_t, int16_t>(13);
  check_concat<int16_t, int8_t>(14);
  check_concat<int8_t, int16_t>(15);
}

}  // namespace
}  // namespace i2x::kernels
