#include "i2x/kernels/copy.h"

#include <gtest/gtest.h>

namespace i2x::kernels {
namespace {

TEST(StridedCopy, TransposesA2x3) {
  // y[j][i] = x[i][j]: walk dims [3, 2] with x strides [1, 3].
  BroadcastShape s;
  s.rank = 2;
  s.dims[0] = 3;
  s.dims[1] = 2;
  s.strides[0][0] = 1;
  s.strides[0][1] = 3;
  const int x[6] = {0, 1, 2, 3, 4, 5};
  int y[6] = {};
  strided_copy<int>(s, 0, x, y);
  const int expected[6] = {0, 3, 1, 4, 2, 5};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(y[i], expected[i]) << i;
}

TEST(StridedCopy, NegativeStrideFromAnOffsetReverses) {
  BroadcastShape s;
  s.rank = 1;
  s.dims[0] = 3;
  s.strides[0][0] = -2;
  const int x[6] = {0, 1, 2, 3, 4, 5};
  int y[3] = {};
  strided_copy<int>(s, 5, x, y);  // x[5], x[3], x[1]
  EXPECT_EQ(y[0], 5);
  EXPECT_EQ(y[1], 3);
  EXPECT_EQ(y[2], 1);
}

TEST(StridedCopy, ZeroStrideRepeats) {
  BroadcastShape s;
  s.rank = 2;
  s.dims[0] = 2;
  s.dims[1] = 2;
  s.strides[0][0] = 0;
  s.strides[0][1] = 1;
  const float x[2] = {7, 8};
  float y[4] = {};
  strided_copy<float>(s, 0, x, y);
  EXPECT_EQ(y[2], 7);
  EXPECT_EQ(y[3], 8);
}

TEST(ConcatPart, PlacesColumnsOfEachRow) {
  const int a[4] = {1, 2, 3, 4};  // [2, 2]
  const int b[2] = {9, 8};        // [2, 1]
  int y[6] = {};
  concat_part<int>(2, 2, 3, 0, a, y);
  concat_part<int>(2, 1, 3, 2, b, y);
  const int expected[6] = {1, 2, 9, 3, 4, 8};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(y[i], expected[i]) << i;
}

}  // namespace
}  // namespace i2x::kernels
