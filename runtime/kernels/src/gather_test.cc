#include "i2x/kernels/gather.h"

#include <gtest/gtest.h>

#include <cstdint>

namespace i2x::kernels {
namespace {

TEST(Gather, RowsWithNegativeIndices) {
  const float data[6] = {0, 1, 10, 11, 20, 21};  // [3, 2], gather along axis 0
  const int64_t indices[2] = {2, -3};
  float y[4] = {};
  EXPECT_EQ((gather<float, int64_t>(1, 3, 2, data, indices, 2, y)), 0);
  EXPECT_EQ(y[0], 20);
  EXPECT_EQ(y[1], 21);
  EXPECT_EQ(y[2], 0);
  EXPECT_EQ(y[3], 1);
}

TEST(Gather, OutOfRangeIndexIsCountedAndZeroedNextToAGoodOne) {
  const float data[3] = {5, 6, 7};
  const int32_t indices[3] = {1, 3, -4};
  float y[3] = {-1, -1, -1};
  EXPECT_EQ((gather<float, int32_t>(1, 3, 1, data, indices, 3, y)), 2);
  EXPECT_EQ(y[0], 6);  // the good index is kept
  EXPECT_EQ(y[1], 0);
  EXPECT_EQ(y[2], 0);
}

// inner == 1 takes the strided path: every (outer, index) slot as the
// row-copy definition, bad indices zeroed and counted once per outer row.
TEST(Gather, SingleElementSlotsOverManyRowsMatchTheRowCopy) {
  constexpr int64_t kOuter = 37, kAxis = 5, kCount = 4;
  int16_t data[kOuter * kAxis];
  for (int64_t i = 0; i < kOuter * kAxis; ++i) data[i] = static_cast<int16_t>(i * 7 - 300);
  const int64_t indices[kCount] = {4, -1, 5, 0};  // 5 is out of range
  int16_t y[kOuter * kCount];
  for (auto& v : y) v = -1;
  EXPECT_EQ((gather<int16_t, int64_t>(kOuter, kAxis, 1, data, indices, kCount, y)), kOuter);
  for (int64_t o = 0; o < kOuter; ++o) {
    EXPECT_EQ(y[o * kCount + 0], data[o * kAxis + 4]);
    EXPECT_EQ(y[o * kCount + 1], data[o * kAxis + 4]);
    EXPECT_EQ(y[o * kCount + 2], 0);
    EXPECT_EQ(y[o * kCount + 3], data[o * kAxis + 0]);
  }
  EXPECT_EQ((gather<int16_t, int64_t>(0, kAxis, 1, data, indices, kCount, y)), 0);
}

TEST(GatherElements, AlongAxis1) {
  // data [2, 3]; indices [2, 2] pick per row.
  const int data[6] = {1, 2, 3, 4, 5, 6};
  const int64_t indices[4] = {2, 0, 1, 7};
  BroadcastShape walk;
  walk.rank = 2;
  walk.dims[0] = 2;
  walk.dims[1] = 2;
  walk.strides[0][0] = 3;  // data: row stride; axis 1 stride 0 (the index picks it)
  walk.strides[0][1] = 0;
  walk.strides[1][0] = 2;  // indices: contiguous [2, 2]
  walk.strides[1][1] = 1;
  int y[4] = {};
  EXPECT_EQ((gather_elements<int, int64_t>(walk, 3, 1, data, indices, y)), 1);
  EXPECT_EQ(y[0], 3);
  EXPECT_EQ(y[1], 1);
  EXPECT_EQ(y[2], 5);
  EXPECT_EQ(y[3], 0);  // index 7 is out of range
}

}  // namespace
}  // namespace i2x::kernels
