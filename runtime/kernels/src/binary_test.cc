#include "i2x/kernels/binary.h"

#include <gtest/gtest.h>

#include <cstdint>

namespace i2x::kernels {
namespace {

// [2, 3] op [3]: the row vector is read with stride 0 along the first axis.
BroadcastShape row_broadcast() {
  BroadcastShape s;
  s.rank = 2;
  s.dims[0] = 2;
  s.dims[1] = 3;
  s.strides[0][0] = 3;
  s.strides[0][1] = 1;
  s.strides[1][0] = 0;
  s.strides[1][1] = 1;
  return s;
}

TEST(Binary, BroadcastsARowOverRows) {
  const float a[6] = {1, 2, 3, 4, 5, 6};
  const float b[3] = {10, 20, 30};
  float y[6] = {};
  binary<float, float, float>(BinaryOp::kAdd, row_broadcast(), a, b, y);
  const float expected[6] = {11, 22, 33, 14, 25, 36};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(y[i], expected[i]) << i;
}

TEST(Binary, ScalarOperandAndComparisonToBool) {
  BroadcastShape s;
  s.rank = 1;
  s.dims[0] = 4;
  s.strides[0][0] = 1;
  s.strides[1][0] = 0;
  const float a[4] = {-1, 0, 2, 3};
  const float two = 2;
  bool greater[4] = {};
  binary<float, float, bool>(BinaryOp::kGreater, s, a, &two, greater);
  EXPECT_FALSE(greater[0]);
  EXPECT_FALSE(greater[2]);
  EXPECT_TRUE(greater[3]);
  bool equal[4] = {};
  binary<float, float, bool>(BinaryOp::kEqual, s, a, &two, equal);
  EXPECT_TRUE(equal[2]);
  EXPECT_FALSE(equal[3]);
}

TEST(Binary, IntegerDivisionByZeroYieldsZeroInsteadOfTrapping) {
  BroadcastShape s;
  s.rank = 1;
  s.dims[0] = 3;
  s.strides[0][0] = 1;
  s.strides[1][0] = 1;
  const int32_t a[3] = {7, 8, -9};
  const int32_t b[3] = {2, 0, 3};
  int32_t y[3] = {};
  binary<int32_t, int32_t, int32_t>(BinaryOp::kDiv, s, a, b, y);
  EXPECT_EQ(y[0], 3);
  EXPECT_EQ(y[1], 0);
  EXPECT_EQ(y[2], -3);
}

TEST(Binary, InPlaceOverTheFirstOperand) {
  float a[6] = {1, 2, 3, 4, 5, 6};
  const float b[3] = {2, 2, 2};
  binary<float, float, float>(BinaryOp::kMul, row_broadcast(), a, b, a);
  EXPECT_EQ(a[5], 12);
  EXPECT_EQ(a[0], 2);
}

TEST(Binary, PowerMixesBaseAndExponentTypes) {
  BroadcastShape s;
  s.rank = 1;
  s.dims[0] = 3;
  s.strides[0][0] = 1;
  s.strides[1][0] = 1;
  const float base[3] = {2, 3, 4};
  const int64_t exponent[3] = {3, 2, 0};
  float y[3] = {};
  power<float, int64_t>(s, base, exponent, y);
  EXPECT_EQ(y[0], 8);
  EXPECT_EQ(y[1], 9);
  EXPECT_EQ(y[2], 1);
}

TEST(Where, PicksPerElementWithBroadcastCondition) {
  BroadcastShape s = row_broadcast();
  // condition [3] broadcast over rows (slot 0), x [2, 3] (slot 1), y scalar (slot 2).
  s.strides[0][0] = 0;
  s.strides[0][1] = 1;
  s.strides[1][0] = 3;
  s.strides[1][1] = 1;
  s.strides[2][0] = 0;
  s.strides[2][1] = 0;
  const bool condition[3] = {true, false, true};
  const float x[6] = {1, 2, 3, 4, 5, 6};
  const float other = -1;
  float y[6] = {};
  where<float>(s, condition, x, &other, y);
  const float expected[6] = {1, -1, 3, 4, -1, 6};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(y[i], expected[i]) << i;
}

TEST(ForEachRow, EmptyDimensionVisitsNothing) {
  BroadcastShape s;
  s.rank = 2;
  s.dims[0] = 0;
  s.dims[1] = 3;
  int rows = 0;
  for_each_row<1>(s, [&](const int64_t*) { ++rows; });
  EXPECT_EQ(rows, 0);
}

}  // namespace
}  // namespace i2x::kernels
