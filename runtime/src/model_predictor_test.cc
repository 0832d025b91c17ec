#include "i2x/runtime/model_predictor.h"

#include <gtest/gtest.h>

#include <array>

namespace i2x::runtime {
namespace {

TEST(ChooseBucket, TheSmallestVariantThatHoldsThePresentAgents) {
  const std::array<int, 4> sizes = {16, 64, 128, 256};
  EXPECT_EQ(choose_bucket(sizes, 0), 0);
  EXPECT_EQ(choose_bucket(sizes, 1), 0);
  EXPECT_EQ(choose_bucket(sizes, 16), 0);
  EXPECT_EQ(choose_bucket(sizes, 17), 1);
  EXPECT_EQ(choose_bucket(sizes, 64), 1);
  EXPECT_EQ(choose_bucket(sizes, 65), 2);
  EXPECT_EQ(choose_bucket(sizes, 129), 3);
  EXPECT_EQ(choose_bucket(sizes, 256), 3);
}

TEST(ChooseBucket, BeyondTheLargestTheLargestAndNoneWhenEmpty) {
  const std::array<int, 2> sizes = {64, 256};
  EXPECT_EQ(choose_bucket(sizes, 300), 1);
  const std::array<int, 1> one = {256};
  EXPECT_EQ(choose_bucket(one, 3), 0);
  EXPECT_EQ(choose_bucket(std::span<const int>{}, 3), -1);
}

}  // namespace
}  // namespace i2x::runtime
