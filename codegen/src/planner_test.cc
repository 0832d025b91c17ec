#include "i2x/codegen/planner.h"

#include <gtest/gtest.h>

namespace i2x::codegen {
namespace {

bool overlap(const Buffer& a, const Buffer& b) {
  const bool in_time = a.first <= b.last && b.first <= a.last;
  const bool in_space = a.offset < b.offset + b.size && b.offset < a.offset + a.size;
  return in_time && in_space;
}

TEST(GreedyBySize, NoTwoLiveBuffersShareBytes) {
  std::vector<Buffer> buffers;
  // A staggered chain of lifetimes with mixed sizes.
  for (int i = 0; i < 40; ++i) {
    Buffer b;
    b.size = 64 * (1 + (i * 7) % 5);
    b.first = i;
    b.last = i + 1 + (i % 3);
    buffers.push_back(b);
  }
  const int64_t arena = place_greedy_by_size(buffers);
  for (size_t i = 0; i < buffers.size(); ++i) {
    EXPECT_GE(buffers[i].offset, 0);
    EXPECT_LE(buffers[i].offset + buffers[i].size, arena);
    for (size_t j = i + 1; j < buffers.size(); ++j)
      EXPECT_FALSE(overlap(buffers[i], buffers[j])) << i << " " << j;
  }
  EXPECT_GE(arena, peak_live(buffers));
}

TEST(GreedyBySize, DisjointLifetimesReuseTheSameBytes) {
  std::vector<Buffer> buffers(3);
  buffers[0] = {256, 0, 1, -1};
  buffers[1] = {128, 2, 3, -1};
  buffers[2] = {256, 4, 5, -1};
  EXPECT_EQ(place_greedy_by_size(buffers), 256);
  EXPECT_EQ(peak_live(buffers), 256);
}

TEST(GreedyBySize, FillsAGapBetweenLiveBuffers) {
  // a [0,10) over steps 0-9 and c [192,...) stay live; b dies at step 1 and
  // frees [64,192) for d.
  std::vector<Buffer> buffers(4);
  buffers[0] = {64, 0, 9, -1};
  buffers[1] = {128, 0, 1, -1};
  buffers[2] = {192, 0, 9, -1};
  buffers[3] = {128, 2, 9, -1};
  const int64_t arena = place_greedy_by_size(buffers);
  EXPECT_EQ(arena, 64 + 128 + 192);
  EXPECT_EQ(arena, peak_live(buffers));
}

}  // namespace
}  // namespace i2x::codegen
