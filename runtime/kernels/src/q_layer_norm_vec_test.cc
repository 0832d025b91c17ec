// q_layer_norm_vec against the scalar reference q_layer_norm: the same bytes
// on seeded random rows (lengths with tails, below one vector, past the
// vector limit), constant rows (zero variance, with and without epsilon),
// extreme values, gammas realistic and arbitrary, beta absent or extreme;
// and the fused LayerNorm -> (Leaky)ReLU against the two references.
#include "i2x/kernels/q_layer_norm_vec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace i2x::kernels {
namespace {

QLeakyRelu random_activation(std::mt19937& rng) {
  const uint32_t kind = rng() % 4;  // ReLU, LeakyReLU, arbitrary multipliers
  if (kind == 3) {
    return {
        QuantizedMultiplier{static_cast<int32_t>(rng()), static_cast<int32_t>(rng() % 62) - 31},
        QuantizedMultiplier{static_cast<int32_t>(rng()), static_cast<int32_t>(rng() % 62) - 31}};
  }
  return q_leaky_relu_params(std::exp2(-(int)(rng() % 12)), std::exp2(-(int)(rng() % 12)),
                             kind == 2 ? 0.1 : 0.0);
}

// q_layer_norm_vec<TIn, TMid> against q_layer_norm, and the fused
// q_layer_norm_leaky_relu_vec<TIn, TMid, TOut> against q_layer_norm then
// q_leaky_relu: rows in several passes of kQLayerNormVecRows and a tail.
template <class TIn, class TMid, class TOut = TMid>
void check_many(uint32_t seed) {
  using TOut_ = TMid;
  std::mt19937 rng(seed);
  for (int i = 0; i < 300; ++i) {
    const int64_t outer = static_cast<int64_t>(i % 3 == 0 ? rng() % 40 : rng() % 4);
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
    std::vector<TOut_> want(x.size() + 1, TOut_{1}), got = want;
    ASSERT_EQ(q_layer_norm(outer, inner, x.data(), p, want.data()),
              q_layer_norm_vec(outer, inner, x.data(), p, got.data()));
    ASSERT_EQ(got, want) << "case " << i << " inner " << inner << " kind " << kind;
    const QLeakyRelu act = random_activation(rng);
    std::vector<TOut> fused_want(x.size() + 1, TOut{1}), fused_got(x.size() + 1, TOut{2});
    fused_got.back() = fused_want.back();
    q_leaky_relu(outer * inner, want.data(), act, fused_want.data());
    ASSERT_EQ((q_layer_norm_leaky_relu_vec<TIn, TMid, TOut>(outer, inner, x.data(), p, act,
                                                            fused_got.data())),
              inner <= kQLayerNormMaxInner);
    if (inner <= kQLayerNormMaxInner) {
      ASSERT_EQ(fused_got, fused_want) << "fused, case " << i << " inner " << inner;
    }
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

TEST(QLayerNormVec, FusedActivationWithOtherOutputTypesMatchesTheTwoOps) {
  check_many<int16_t, int16_t, int8_t>(5);
  check_many<int8_t, int8_t, int16_t>(6);
  check_many<int16_t, int8_t, int16_t>(7);
}

// A pass of rows where some rows take the reference (inverse root 2^31) and
// the others the lanes, fused or not.
TEST(QLayerNormVec, FallbackRowsInsideAPassMatchTheReference) {
  constexpr int64_t kN = 64, kOuter = 11;
  std::mt19937 rng(8);
  std::vector<int16_t> x(static_cast<size_t>(kN * kOuter));
  for (int64_t o = 0; o < kOuter; ++o) {
    for (int64_t i = 0; i < kN; ++i) {
      x[o * kN + i] = o % 3 == 1 ? static_cast<int16_t>(i % 2 ? -1 : 1)
                                 : static_cast<int16_t>(static_cast<int32_t>(rng() % 2001) - 1000);
    }
  }
  std::vector<QuantizedMultiplier> gamma(kN, q_layer_norm_gamma(0.7, 1.0 / 300));
  QLayerNorm p;
  p.gamma = gamma.data();
  std::vector<int16_t> want(x.size()), got(x.size());
  ASSERT_TRUE(q_layer_norm(kOuter, kN, x.data(), p, want.data()));
  ASSERT_TRUE(q_layer_norm_vec(kOuter, kN, x.data(), p, got.data()));
  ASSERT_EQ(got, want);
  const QLeakyRelu relu = q_leaky_relu_params(1.0 / 300, 1.0 / 250, 0.0);
  std::vector<int8_t> fused_want(x.size()), fused_got(x.size());
  q_leaky_relu(kOuter * kN, want.data(), relu, fused_want.data());
  ASSERT_TRUE((q_layer_norm_leaky_relu_vec<int16_t, int16_t, int8_t>(kOuter, kN, x.data(), p, relu,
                                                                     fused_got.data())));
  ASSERT_EQ(fused_got, fused_want);
}

}  // namespace
}  // namespace i2x::kernels
