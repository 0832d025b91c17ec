#include "i2x/kernels/softmax.h"

#include <gtest/gtest.h>

#include <cmath>

namespace i2x::kernels {
namespace {

TEST(Softmax, RowsSumToOneAndLargeLogitsStayFinite) {
  const float x[6] = {1000, 1001, 1002, -1, 0, 1};
  float y[6];
  softmax<float>(2, 3, 1, x, y);
  for (int row = 0; row < 2; ++row) {
    float sum = 0;
    for (int i = 0; i < 3; ++i) {
      EXPECT_TRUE(std::isfinite(y[row * 3 + i]));
      sum += y[row * 3 + i];
    }
    EXPECT_NEAR(sum, 1.0f, 1e-6f);
  }
  // Shift invariance: both rows are the same logits up to a constant.
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(y[i], y[3 + i], 1e-6f);
  EXPECT_NEAR(y[2], std::exp(1.0f) / (std::exp(-1.0f) + 1.0f + std::exp(1.0f)), 1e-6f);
}

TEST(Softmax, AlongAMiddleAxis) {
  // x [1, 2, 2], softmax over axis 1 (stride 2 between its elements).
  const float x[4] = {0, 5, 0, 5};
  float y[4];
  softmax<float>(1, 2, 2, x, y);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(y[i], 0.5f, 1e-6f);
}

}  // namespace
}  // namespace i2x::kernels
