#include "i2x/runtime/cv_predictor.h"

#include <gtest/gtest.h>

#include <array>
#include <limits>

namespace i2x::runtime {
namespace {

constexpr float kDt = 0.1f;

TEST(CvPredictor, UsesReportedVelocity) {
  std::array<HistoryStep, 3> h{};
  h[2] = {{10.0f, 5.0f}, {2.0f, -1.0f}, true};
  std::array<Vec2, 50> f{};
  ASSERT_TRUE(cv_predict(h, kDt, f));
  EXPECT_NEAR(f[0].x, 10.2f, 1e-5f);
  EXPECT_NEAR(f[0].y, 4.9f, 1e-5f);
  EXPECT_NEAR(f[49].x, 20.0f, 1e-4f);
  EXPECT_NEAR(f[49].y, 0.0f, 1e-4f);
}

TEST(CvPredictor, FiniteDifferenceAcrossDropOut) {
  std::array<HistoryStep, 4> h{};
  h[0] = {{0.0f, 0.0f}, {}, true};
  h[1] = {{0.0f, 0.0f}, {}, false};  // drop-out: values must not be read
  h[1].position = {1e9f, 1e9f};
  h[2] = {{2.0f, 1.0f}, {}, true};
  Vec2 v;
  ASSERT_TRUE(cv_velocity(h, kDt, &v));
  EXPECT_NEAR(v.x, 10.0f, 1e-4f);  // 2 m over 0.2 s
  EXPECT_NEAR(v.y, 5.0f, 1e-4f);
  // The newest step (index 3) is missing: prediction starts one step later.
  std::array<Vec2, 2> f{};
  ASSERT_TRUE(cv_predict(h, kDt, f));
  EXPECT_NEAR(f[0].x, 4.0f, 1e-4f);
  EXPECT_NEAR(f[1].x, 5.0f, 1e-4f);
}

TEST(CvPredictor, NoValidStepLeavesOutputUntouched) {
  std::array<HistoryStep, 5> h{};
  std::array<Vec2, 3> f{};
  f[1] = {7.0f, 7.0f};
  EXPECT_FALSE(cv_predict(h, kDt, f));
  EXPECT_EQ(f[1].x, 7.0f);
}

TEST(CvPredictor, SingleStepWithNonFiniteVelocityStands) {
  std::array<HistoryStep, 1> h{};
  h[0] = {{3.0f, 4.0f}, {std::numeric_limits<float>::quiet_NaN(), 0.0f}, true};
  std::array<Vec2, 2> f{};
  ASSERT_TRUE(cv_predict(h, kDt, f));
  EXPECT_EQ(f[1].x, 3.0f);
  EXPECT_EQ(f[1].y, 4.0f);
}

}  // namespace
}  // namespace i2x::runtime
