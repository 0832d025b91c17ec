#include "i2x/testing/allocation_counter.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>
#include <vector>

namespace i2x::testing {
namespace {

TEST(AllocationCounter, CountsNewInsideScopeOnly) {
  auto outside = std::make_unique<int>(1);
  CountAllocations scope;
  EXPECT_EQ(scope.count(), 0u);
  std::vector<int> v(100);
  auto p = std::make_unique<double>(2.0);
  EXPECT_EQ(scope.count(), 2u);
}

TEST(AllocationCounter, ReservedVectorDoesNotAllocate) {
  std::vector<int> v;
  v.reserve(64);
  CountAllocations scope;
  for (int i = 0; i < 64; ++i) v.push_back(i);
  EXPECT_EQ(scope.count(), 0u);
  v.push_back(65);  // past the reservation
  EXPECT_GE(scope.count(), 1u);
}

#if !I2X_HAS_SANITIZER
void* volatile g_sink = nullptr;  // keeps the compiler from eliding malloc/free

TEST(AllocationCounter, CountsMalloc) {
  CountAllocations scope;
  g_sink = std::malloc(32);
  std::free(g_sink);
  EXPECT_EQ(scope.count(), 1u);
}
#endif

}  // namespace
}  // namespace i2x::testing
