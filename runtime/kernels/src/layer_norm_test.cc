#include "i2x/kernels/layer_norm.h"

#include <gtest/gtest.h>

#include <cmath>

namespace i2x::kernels {
namespace {

TEST(LayerNorm, NormalisesEachRowThenScalesAndShifts) {
  const float x[6] = {1, 2, 3, 10, 10, 10};
  const float scale[3] = {1, 2, 1};
  const float bias[3] = {0, 0, 5};
  float y[6];
  float mean[2];
  float inv[2];
  layer_norm<float>(2, 3, 1e-5f, x, scale, bias, y, mean, inv);
  const float sd = std::sqrt(2.0f / 3.0f + 1e-5f);
  EXPECT_NEAR(y[0], -1.0f / sd, 1e-5f);
  EXPECT_NEAR(y[1], 0.0f, 1e-6f);
  EXPECT_NEAR(y[2], 1.0f / sd + 5.0f, 1e-5f);
  EXPECT_FLOAT_EQ(mean[0], 2.0f);
  EXPECT_NEAR(inv[0], 1.0f / sd, 1e-5f);
  // A constant row has zero variance: epsilon keeps it finite.
  EXPECT_FLOAT_EQ(y[3], 0.0f);
  EXPECT_FLOAT_EQ(y[5], 5.0f);
  EXPECT_FLOAT_EQ(mean[1], 10.0f);
}

TEST(LayerNorm, NoBias) {
  const float x[2] = {-1, 1};
  const float scale[2] = {1, 1};
  float y[2];
  layer_norm<float>(1, 2, 0.0f, x, scale, nullptr, y);
  EXPECT_FLOAT_EQ(y[0], -1.0f);
  EXPECT_FLOAT_EQ(y[1], 1.0f);
}

}  // namespace
}  // namespace i2x::kernels
