#include "i2x/runtime/track_table.h"

#include <gtest/gtest.h>

#include <limits>
#include <vector>

#include "i2x/testing/allocation_counter.h"

namespace i2x::runtime {
namespace {

AgentObservation at(int64_t id, float x, float y = 0.0f) {
  AgentObservation o;
  o.track_id = id;
  o.position = {x, y};
  o.velocity = {1.0f, 0.0f};
  o.length = 4.5f;
  o.width = 1.8f;
  return o;
}

TrackTableConfig small(int capacity, int history = 5, int max_missing = 2) {
  TrackTableConfig c;
  c.capacity = capacity;
  c.history_steps = history;
  c.max_missing_steps = max_missing;
  return c;
}

TEST(TrackTable, HistoryIsOldestFirstAndMasksDropOuts) {
  TrackTable table(small(4, 5, 10));
  for (int step = 0; step < 7; ++step) {
    table.begin_step();
    if (step != 4) table.observe(at(42, static_cast<float>(step)));  // drop-out at step 4
    table.end_step();
  }
  const int slot = table.find(42);
  ASSERT_GE(slot, 0);
  std::vector<TrackStep> h(5);
  table.history(slot, h);
  // Window holds steps 2..6.
  EXPECT_TRUE(h[0].motion.valid);
  EXPECT_FLOAT_EQ(h[0].motion.position.x, 2.0f);
  EXPECT_FLOAT_EQ(h[1].motion.position.x, 3.0f);
  EXPECT_FALSE(h[2].motion.valid);
  EXPECT_FLOAT_EQ(h[3].motion.position.x, 5.0f);
  EXPECT_FLOAT_EQ(h[4].motion.position.x, 6.0f);
}

TEST(TrackTable, YoungTrackHasInvalidPast) {
  TrackTable table(small(4, 5));
  table.begin_step();
  table.observe(at(1, 0.0f));
  table.end_step();
  table.begin_step();
  table.observe(at(1, 1.0f));
  table.observe(at(2, 9.0f));  // new in the second step
  std::vector<TrackStep> h(5);
  table.history(table.find(2), h);
  for (int i = 0; i < 4; ++i) EXPECT_FALSE(h[static_cast<size_t>(i)].motion.valid) << i;
  EXPECT_TRUE(h[4].motion.valid);
  table.history(table.find(1), h);
  EXPECT_FALSE(h[2].motion.valid);
  EXPECT_TRUE(h[3].motion.valid);
  EXPECT_TRUE(h[4].motion.valid);
}

TEST(TrackTable, SlotReuseDoesNotLeakThePreviousTrack) {
  TrackTable table(small(1, 4, 0));
  table.begin_step();
  table.observe(at(1, 5.0f));
  table.end_step();
  table.begin_step();  // 1 unobserved -> evicted at end_step (max_missing 0)
  table.end_step();
  EXPECT_EQ(table.find(1), -1);
  EXPECT_EQ(table.counters().evicted_missing, 1u);
  table.begin_step();
  ASSERT_TRUE(table.observe(at(2, 7.0f)));
  std::vector<TrackStep> h(4);
  table.history(table.find(2), h);
  EXPECT_FALSE(h[0].motion.valid);
  EXPECT_FALSE(h[1].motion.valid);
  EXPECT_FALSE(h[2].motion.valid);
  EXPECT_TRUE(h[3].motion.valid);
}

TEST(TrackTable, EvictsAfterMaxMissingSteps) {
  TrackTable table(small(4, 5, 2));
  table.begin_step();
  table.observe(at(7, 0.0f));
  table.end_step();
  for (int i = 0; i < 2; ++i) {
    table.begin_step();
    table.end_step();
    EXPECT_GE(table.find(7), 0) << "still within max_missing after " << i + 1;
  }
  table.begin_step();
  table.end_step();
  EXPECT_EQ(table.find(7), -1);
  EXPECT_EQ(table.size(), 0);
}

TEST(TrackTable, FullTableMakesRoomFromStaleTracksFirst) {
  TrackTable table(small(2, 5, 5));
  table.begin_step();
  table.observe(at(1, 1.0f));
  table.observe(at(2, 2.0f));
  table.end_step();
  table.begin_step();
  table.observe(at(1, 1.0f));
  EXPECT_TRUE(table.observe(at(3, 90.0f)));  // far, but 2 is unseen this step
  EXPECT_EQ(table.find(2), -1);
  EXPECT_GE(table.find(1), 0);
  EXPECT_EQ(table.counters().evicted_for_capacity, 1u);
}

TEST(TrackTable, FullTableKeepsAgentsNearestTheCentre) {
  TrackTable table(small(2));
  table.begin_step();
  EXPECT_TRUE(table.observe(at(1, 10.0f)));
  EXPECT_TRUE(table.observe(at(2, 50.0f)));
  EXPECT_FALSE(table.observe(at(3, 80.0f)));  // farther than everyone: refused
  EXPECT_TRUE(table.observe(at(4, 5.0f)));    // nearer: replaces id 2
  EXPECT_EQ(table.find(2), -1);
  EXPECT_GE(table.find(1), 0);
  EXPECT_GE(table.find(4), 0);
  EXPECT_EQ(table.counters().rejected_capacity, 1u);
  EXPECT_EQ(table.counters().evicted_for_capacity, 1u);
}

TEST(TrackTable, RefusesDuplicatesAndNonFiniteWithoutLosingTheGoodOne) {
  TrackTable table(small(4));
  table.begin_step();
  EXPECT_TRUE(table.observe(at(1, 3.0f)));
  EXPECT_FALSE(table.observe(at(1, 99.0f)));
  AgentObservation bad = at(2, std::numeric_limits<float>::quiet_NaN());
  EXPECT_FALSE(table.observe(bad));
  bad = at(3, 1.0f);
  bad.heading = std::numeric_limits<float>::infinity();
  EXPECT_FALSE(table.observe(bad));
  EXPECT_EQ(table.counters().rejected_duplicate, 1u);
  EXPECT_EQ(table.counters().rejected_non_finite, 2u);
  ASSERT_NE(table.newest(table.find(1)), nullptr);
  EXPECT_FLOAT_EQ(table.newest(table.find(1))->motion.position.x, 3.0f);
  EXPECT_EQ(table.find(2), -1);
}

TEST(TrackTable, IndexSurvivesHeavyChurn) {
  // Thousands of ids passing through a small table exercise backward-shift
  // deletion; every live id must stay findable and every dead one gone.
  TrackTable table(small(16, 3, 0));
  int64_t next = 1000;
  for (int step = 0; step < 500; ++step) {
    table.begin_step();
    for (int i = 0; i < 16; ++i) table.observe(at(next + i, static_cast<float>(i)));
    table.end_step();
    for (int i = 0; i < 16; ++i) ASSERT_GE(table.find(next + i), 0) << step;
    // The crowd before went unobserved and max_missing is 0: all of it is gone.
    for (int i = 0; i < 16; ++i) ASSERT_EQ(table.find(next - 16 + i), -1) << step;
    next += (step % 3 == 0) ? 16 : 0;  // a new crowd every third step
  }
  EXPECT_EQ(table.size(), 16);
}

TEST(TrackTable, StepsDoNotAllocateAfterConstruction) {
  TrackTable table(small(256, 50, 10));
  std::vector<AgentObservation> crowd;
  for (int i = 0; i < 300; ++i) crowd.push_back(at(i, static_cast<float>(i % 97), i * 0.5f));
  std::vector<TrackStep> h(50);
  testing::CountAllocations scope;
  for (int step = 0; step < 120; ++step) {
    table.begin_step();
    for (int i = 0; i < 300; ++i) {
      if ((i + step) % 11 != 0) table.observe(crowd[static_cast<size_t>((i + step * 7) % 300)]);
    }
    table.end_step();
    for (const int slot : table.live_slots()) table.history(slot, h);
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(table.size(), 256);
}

}  // namespace
}  // namespace i2x::runtime
