#include "i2x/kernels/reduce.h"

#include <gtest/gtest.h>

#include <cstdint>

namespace i2x::kernels {
namespace {

// x [2, 3, 2] reduced over axes 0 and 2, kept axis 1.
ReduceShape outer_and_inner() {
  ReduceShape s;
  s.kept.rank = 1;
  s.kept.dims[0] = 3;
  s.kept.strides[0][0] = 2;
  s.reduced.rank = 2;
  s.reduced.dims[0] = 2;
  s.reduced.dims[1] = 2;
  s.reduced.strides[0][0] = 6;
  s.reduced.strides[0][1] = 1;
  return s;
}

TEST(Reduce, SumMeanMaxOverNonAdjacentAxes) {
  float x[12];
  for (int i = 0; i < 12; ++i) x[i] = static_cast<float>(i);
  float y[3];
  reduce<float>(ReduceOp::kSum, outer_and_inner(), x, y);
  EXPECT_EQ(y[0], 0 + 1 + 6 + 7);
  EXPECT_EQ(y[2], 4 + 5 + 10 + 11);
  reduce<float>(ReduceOp::kMean, outer_and_inner(), x, y);
  EXPECT_EQ(y[1], (2 + 3 + 8 + 9) / 4.0f);
  reduce<float>(ReduceOp::kMax, outer_and_inner(), x, y);
  EXPECT_EQ(y[1], 9);
}

TEST(Reduce, EverythingToAScalar) {
  ReduceShape s;  // kept rank 0: one output
  s.reduced.rank = 1;
  s.reduced.dims[0] = 4;
  s.reduced.strides[0][0] = 1;
  const float x[4] = {-5, -2, -7, -3};
  float y;
  reduce<float>(ReduceOp::kMax, s, x, &y);
  EXPECT_EQ(y, -2);
}

TEST(ArgMax, FirstOrLastOfTies) {
  const float x[6] = {1, 5, 5, 2, 2, 0};  // [2, 3], along axis 1
  int64_t y[2];
  argmax<float>(2, 3, 1, false, x, y);
  EXPECT_EQ(y[0], 1);
  EXPECT_EQ(y[1], 0);
  argmax<float>(2, 3, 1, true, x, y);
  EXPECT_EQ(y[0], 2);
  EXPECT_EQ(y[1], 1);
}

}  // namespace
}  // namespace i2x::kernels
