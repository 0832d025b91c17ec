#include "i2x/kernels/simd.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace i2x::kernels::simd {
namespace {

template <int N>
void expect_reduce_each_matches_reduce_add() {
  std::mt19937 rng(N);
  std::uniform_real_distribution<float> u(-10.0f, 10.0f);
  F32Vec v[N];
  for (F32Vec& x : v) {
    for (int i = 0; i < kF32Lanes; ++i) x[i] = u(rng);
  }
  const F32Vec sums = reduce_each<N>(v);
  for (int i = 0; i < N; ++i) EXPECT_EQ(sums[i], reduce_add(v[i])) << "vector " << i;
}

TEST(Simd, SumEachIsReduceAddOfEveryVectorBitForBit) {
  expect_reduce_each_matches_reduce_add<1>();
  expect_reduce_each_matches_reduce_add<2>();
  expect_reduce_each_matches_reduce_add<4>();
  if constexpr (kF32Lanes >= 8) expect_reduce_each_matches_reduce_add<8>();
  if constexpr (kF32Lanes >= 16) expect_reduce_each_matches_reduce_add<16>();
}

TEST(Simd, ReduceAddSumsByHalving) {
  float lanes[kF32Lanes];
  for (int i = 0; i < kF32Lanes; ++i) lanes[i] = 1.0f;
  lanes[0] = 1e8f;  // the 1s are absorbed only when added to it one by one
  lanes[kF32Lanes / 2] = -1e8f;
  EXPECT_EQ(reduce_add(load(lanes)), static_cast<float>(kF32Lanes - 2));
}

TEST(Simd, SplatKeepsNegativeZeroAndLeakyReluMatchesTheGraph) {
  EXPECT_TRUE(std::signbit(splat(-0.0f)[kF32Lanes - 1]));
  float lanes[kF32Lanes];
  for (int i = 0; i < kF32Lanes; ++i) lanes[i] = static_cast<float>(i) - 2.5f;
  const F32Vec y = leaky_relu(load(lanes), 0.2f);
  for (int i = 0; i < kF32Lanes; ++i) {
    EXPECT_EQ(y[i], lanes[i] >= 0.0f ? lanes[i] : lanes[i] * 0.2f);
  }
  EXPECT_EQ(reduce_max(load(lanes)), lanes[kF32Lanes - 1]);
  // Exactly the graph's select, also where a * alpha is NaN.
  EXPECT_EQ(leaky_relu(splat(INFINITY), 0.0f)[0], INFINITY);
  EXPECT_TRUE(std::isnan(leaky_relu(splat(-INFINITY), 0.0f)[0]));
}

}  // namespace
}  // namespace i2x::kernels::simd
