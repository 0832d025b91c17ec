#include <gtest/gtest.h>
TEST(Placeholder, K) {}
