#include <gtest/gtest.h>

#include "i2x/runtime/deadline_monitor.h"
#include "i2x/runtime/latency_recorder.h"
#include "i2x/testing/allocation_counter.h"

namespace i2x::runtime {
namespace {

TEST(LatencyRecorder, NearestRankPercentiles) {
  LatencyRecorder r(1000);
  for (int i = 100; i >= 1; --i) r.record(i);  // 1..100 in reverse
  const LatencySummary s = r.summary();
  EXPECT_EQ(s.count, 100u);
  EXPECT_EQ(s.p50_ns, 50);
  EXPECT_EQ(s.p99_ns, 99);
  EXPECT_EQ(s.max_ns, 100);
}

TEST(LatencyRecorder, WindowKeepsTheNewestButMaxKeepsAll) {
  LatencyRecorder r(10);
  r.record(1'000'000);
  for (int i = 0; i < 10; ++i) r.record(5);
  const LatencySummary s = r.summary();
  EXPECT_EQ(s.p99_ns, 5);
  EXPECT_EQ(s.max_ns, 1'000'000);
  EXPECT_EQ(s.count, 11u);
}

TEST(LatencyRecorder, EmptyAndNoAllocation) {
  LatencyRecorder r(64);
  EXPECT_EQ(r.summary().count, 0u);
  uint64_t allocations = 0;
  LatencySummary s;
  {
    testing::CountAllocations scope;
    for (int i = 0; i < 1000; ++i) r.record(i);
    s = r.summary();
    allocations = scope.count();
  }
  EXPECT_EQ(s.p50_ns, 967);  // window holds 936..999: the 32nd of 64
  EXPECT_EQ(allocations, 0u);
}

TEST(DeadlineMonitor, FirstCycleRunsTheModel) {
  DeadlineMonitor m(100'000'000);
  EXPECT_TRUE(m.model_fits(5'000'000));
}

TEST(DeadlineMonitor, FallsBackWhenTheSlowestRecentRunWouldOverrun) {
  DeadlineMonitor m(100'000'000, 1.2);
  m.record_model_run(60'000'000);
  m.record_model_run(40'000'000);
  EXPECT_EQ(m.model_estimate_ns(), 72'000'000);
  EXPECT_TRUE(m.model_fits(28'000'000));
  EXPECT_FALSE(m.model_fits(29'000'000));
  // The slow run ages out of the window.
  for (int i = 0; i < DeadlineMonitor::kWindow; ++i) m.record_model_run(10'000'000);
  EXPECT_TRUE(m.model_fits(80'000'000));
}

TEST(DeadlineMonitor, CountsOverruns) {
  DeadlineMonitor m(100);
  m.record_cycle(100);
  m.record_cycle(101);
  m.record_fallback();
  EXPECT_EQ(m.counters().overruns, 1u);
  EXPECT_EQ(m.counters().fallback_cycles, 1u);
}

}  // namespace
}  // namespace i2x::runtime
