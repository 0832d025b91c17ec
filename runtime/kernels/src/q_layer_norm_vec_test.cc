// q_layer_norm_vec against the scalar reference q_layer_norm: the same bytes
// on seeded random rows (lengths with tails, below one vector, past the
// vector limit), constant rows (zero variance, with and without epsilon),
// extreme values, gammas realistic and arbitrary, beta absent or extreme.
#include "i2x/kernels/q_layer_norm_vec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace i2x::kernels {
namespace {

template <class TIn, class TOut>
void check_many(uint32_t seed) {
  std::mt19937 rng(seed);
  for (int i = 0; i < 300; ++i) {
    const int64_t outer = static_cast<int64_t>(rng() % 4);
    const int64_t inner = i == 0 ? 300 : static_cast<int64_t>(rng() % 140 + 1);
    std::uniform_int_distribution<int32_t> any(std::numeric_limits<TIn>::min(),
                                               std::numeric_limits<TIn>::max());
    std::vector<TIn> x(static_cast<size_t>(outer * inner));
    const uint32_t kind = rng() % 5;  // 0: constant rows, 1: extremes only, else random
    const TIn constant = static_cast<TIn>(any(rng));
    for (auto& v : x) {
      v = kind == 0 ? constant
                    : (kind == 1 ? (rng() % 2 ? std::numeric_limits<TIn>::min()
                                              : std::numeric_limits<TIn>::max())
                                 : static_cast<TIn>(any(rng)));
    }
    std::vector<QuantizedMultiplier> gamma(static_cast<size_t>(inner));
    std::vector<int32_t> beta(static_cast<size_t>(inner));
    for (size_t c = 0; c < gamma.size(); ++c) {
      gamma[c] = rng() % 4 == 0
                     ? QuantizedMultiplier{static_cast<int32_t>(rng()),
                                           static_cast<int32_t>(rng() % 62) - 31}
                     : q_layer_norm_gamma(std::uniform_real_distribution<double>(-2, 2)(rng),
                                          std::exp2(-(int)(rng() % 12)));
      beta[c] = rng() % 8 == 0 ? (rng() % 2 ? INT32_MAX : -INT32_MAX)
                               : static_cast<int32_t>(rng() % 2001) - 1000;
    }
    QLayerNorm p;
    p.epsilon = rng() % 3 == 0 ? 0 : static_cast<int64_t>(rng() % 100000);
    p.gamma = gamma.data();
    p.beta = rng() % 3 == 0 ? nullptr : beta.data();
    std::vector<TOut> want(x.size() + 1, TOut{1}), got = want;
    ASSERT_EQ(q_layer_norm(outer, inner, x.data(), p, want.data()),
              q_layer_norm_vec(outer, inner, x.data(), p, got.data()));
    ASSERT_EQ(got, want) << "case " << i << " inner " << inner << " kind " << kind;
  }
}

TEST(QLayerNormVec, BranchlessSquareRootIsTheReferences) {
  std::mt19937_64 rng(5);
  for (int i = 0; i < 100000; ++i) {
    const uint64_t v = rng() >> (rng() % 64);
    ASSERT_EQ(detail::q_isqrt_branchless(v), q_isqrt(v)) << v;
  }
  for (const uint64_t v : {uint64_t{0}, uint64_t{1}, uint64_t{1} << 60, (uint64_t{1} << 62) - 1,
                           ~uint64_t{0}, uint64_t{4294967295} * 4294967295}) {
    ASSERT_EQ(detail::q_isqrt_branchless(v), q_isqrt(v)) << v;
  }
}

// Rows of +a, -a (n = 16, a = 1, no epsilon: v = 256, root 2^30, the inverse
// root exactly 2^31) whose inverse root does not fit an int32 lane: the row
// falls back to the reference (a lane product would read it as -2^31).
TEST(QLayerNormVec, RowsWhoseInverseRootFillsThirtyTwoBitsMatchTheReference) {
  for (const int64_t n : {2, 4, 16, 64, 256}) {
    for (const int a : {1, 2, 3, 127}) {
      for (const int64_t epsilon : {0, 1}) {
        std::vector<int8_t> x(static_cast<size_t>(n));
        for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<int8_t>(i % 2 ? -a : a);
        std::vector<QuantizedMultiplier> gamma(x.size(), q_layer_norm_gamma(1.0, 1.0 / 127));
        QLayerNorm p;
        p.epsilon = epsilon;
        p.gamma = gamma.data();
        std::vector<int8_t> want(x.size() + 1, 1), got = want;
        ASSERT_EQ(q_layer_norm(1, n, x.data(), p, want.data()),
                  q_layer_norm_vec(1, n, x.data(), p, got.data()));
        ASSERT_EQ(got, want) << "n " << n << " a " << a << " epsilon " << epsilon;
      }
    }
  }
}

TEST(QLayerNormVec, MatchesTheReference) {
  check_many<int8_t, int8_t>(1);
  check_many<int16_t, int16_t>(2);
  check_many<int16_t, int8_t>(3);
  check_many<int8_t, int16_t>(4);
}

}  // namespace
}  // namespace i2x::kernels
