#include "i2x/kernels/elementwise.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>

namespace i2x::kernels {
namespace {

TEST(Unary, MatchesTheLibm) {
  const float x[4] = {-2.0f, -0.5f, 0.25f, 3.0f};
  float y[4];
  unary<float>(UnaryOp::kSigmoid, x, y, 4);
  for (int i = 0; i < 4; ++i) EXPECT_FLOAT_EQ(y[i], 1.0f / (1.0f + std::exp(-x[i])));
  unary<float>(UnaryOp::kAtan, x, y, 4);
  for (int i = 0; i < 4; ++i) EXPECT_FLOAT_EQ(y[i], std::atan(x[i]));
  unary<float>(UnaryOp::kTanh, x, y, 4);
  for (int i = 0; i < 4; ++i) EXPECT_FLOAT_EQ(y[i], std::tanh(x[i]));
}

TEST(Unary, LeakyReluAndClipUseTheirParameters) {
  float x[4] = {-2.0f, -0.5f, 0.25f, 3.0f};
  float y[4];
  unary<float>(UnaryOp::kLeakyRelu, x, y, 4, 0.1f);
  EXPECT_FLOAT_EQ(y[0], -0.2f);
  EXPECT_FLOAT_EQ(y[3], 3.0f);
  unary<float>(UnaryOp::kClip, x, x, 4, -1.0f, 1.0f);  // in place
  EXPECT_EQ(x[0], -1.0f);
  EXPECT_EQ(x[2], 0.25f);
  EXPECT_EQ(x[3], 1.0f);
}

TEST(Unary, NotOnBool) {
  const bool x[2] = {true, false};
  bool y[2];
  unary<bool>(UnaryOp::kNot, x, y, 2);
  EXPECT_FALSE(y[0]);
  EXPECT_TRUE(y[1]);
}

TEST(Cast, SaturatesOutOfRangeAndNaN) {
  const float x[4] = {1e20f, -1e20f, std::numeric_limits<float>::quiet_NaN(), -3.7f};
  int32_t y[4];
  cast<float, int32_t>(x, y, 4);
  EXPECT_EQ(y[0], std::numeric_limits<int32_t>::max());
  EXPECT_EQ(y[1], std::numeric_limits<int32_t>::lowest());
  EXPECT_EQ(y[2], 0);
  EXPECT_EQ(y[3], -3);  // toward zero, as a C++ conversion and numpy's astype
}

TEST(Cast, ToBoolIsNonZero) {
  const float x[3] = {0.0f, -0.0f, 0.5f};
  bool y[3];
  cast<float, bool>(x, y, 3);
  EXPECT_FALSE(y[0]);
  EXPECT_FALSE(y[1]);
  EXPECT_TRUE(y[2]);
}

}  // namespace
}  // namespace i2x::kernels
