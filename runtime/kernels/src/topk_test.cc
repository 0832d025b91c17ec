#include "i2x/kernels/topk.h"

#include <gtest/gtest.h>

#include <cstdint>

namespace i2x::kernels {
namespace {

TEST(TopK, LargestInOrderTiesByLowerIndex) {
  const float x[6] = {3, 9, 3, 7, 9, 1};
  float v[3];
  int64_t i[3];
  topk<float>(1, 6, 1, 3, true, x, v, i);
  EXPECT_EQ(v[0], 9);
  EXPECT_EQ(i[0], 1);
  EXPECT_EQ(v[1], 9);
  EXPECT_EQ(i[1], 4);
  EXPECT_EQ(v[2], 7);
  EXPECT_EQ(i[2], 3);
}

TEST(TopK, SmallestAlongAnInnerStride) {
  // x [3, 2], top-2 smallest along axis 0 for each column.
  const int x[6] = {5, 0, 1, 4, 3, 2};
  int v[4];
  int64_t i[4];
  topk<int>(1, 3, 2, 2, false, x, v, i);
  EXPECT_EQ(v[0], 1);  // column 0: 1 (row 1), 3 (row 2)
  EXPECT_EQ(i[0], 1);
  EXPECT_EQ(v[2], 3);
  EXPECT_EQ(i[2], 2);
  EXPECT_EQ(v[1], 0);  // column 1: 0 (row 0), 2 (row 2)
  EXPECT_EQ(v[3], 2);
  EXPECT_EQ(i[3], 2);
}

}  // namespace
}  // namespace i2x::kernels
