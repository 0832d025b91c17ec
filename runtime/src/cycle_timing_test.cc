#include <gtest/gtest.h>

#include <vector>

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

// One cycle of the monitor: the plan for `elapsed`, then (when it runs) a
// model run of `model_ns`. Returns whether the model ran.
bool cycle(DeadlineMonitor& m, int64_t model_ns, int64_t elapsed = 0, int size_ran = -1,
           bool hold_binds = false) {
  const ModelPlan plan = m.plan(elapsed);
  if (!plan.run) {
    m.record_skip();
    m.record_cycle(elapsed);
    return false;
  }
  m.record_model_run(plan, {elapsed, model_ns, true, size_ran, hold_binds});
  m.record_cycle(elapsed + model_ns);
  return true;
}

constexpr int64_t kMs = 1'000'000;

TEST(DeadlineMonitor, FirstCycleRunsTheModel) {
  DeadlineMonitor m(100 * kMs);
  const ModelPlan p = m.plan(5 * kMs);
  EXPECT_TRUE(p.run);
  EXPECT_FALSE(p.probe);
  EXPECT_EQ(p.size_cap, -1);
}

TEST(DeadlineMonitor, FallsBackWhenTheEstimateWouldOverrun) {
  DeadlineMonitor m(100 * kMs);
  for (int i = 0; i < 8; ++i) cycle(m, 60 * kMs);
  EXPECT_EQ(m.model_estimate_ns(), 72 * kMs);
  EXPECT_TRUE(m.plan(28 * kMs).run);
  EXPECT_FALSE(m.plan(29 * kMs).run);
}

TEST(DeadlineMonitor, TheEstimateIgnoresTheSlowestEighthOfTheWindow) {
  DeadlineMonitor m(100 * kMs);
  for (int i = 0; i < DeadlineMonitor::kWindow; ++i) cycle(m, 10 * kMs);
  cycle(m, 90 * kMs);  // in time, but an outlier: 90 * 1.2 would not fit
  cycle(m, 80 * kMs);
  EXPECT_EQ(m.model_estimate_ns(), 12 * kMs);
  cycle(m, 70 * kMs);  // three of sixteen: the third slowest counts
  EXPECT_EQ(m.model_estimate_ns(), 84 * kMs);
  // Outliers age out of the window.
  for (int i = 0; i < DeadlineMonitor::kWindow; ++i) cycle(m, 10 * kMs);
  EXPECT_EQ(m.model_estimate_ns(), 12 * kMs);
}

TEST(DeadlineMonitor, OneSlowRunIsAStallThatCostsNoCycle) {
  DeadlineMonitor m(100 * kMs);
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(cycle(m, 5 * kMs));
  EXPECT_TRUE(cycle(m, 150 * kMs));  // overran: the process was stopped
  EXPECT_EQ(m.counters().slow_runs, 1u);
  EXPECT_EQ(m.counters().overruns, 1u);
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(cycle(m, 5 * kMs)) << i;
  EXPECT_EQ(m.counters().stalls, 1u);
  EXPECT_EQ(m.counters().slowdowns, 0u);
  EXPECT_EQ(m.counters().fallback_cycles, 0u);
  EXPECT_EQ(m.model_estimate_ns(), 6 * kMs);
}

TEST(DeadlineMonitor, SlowRunsInARowFallBackThenProbesRecover) {
  DeadlineMonitor m(100 * kMs);
  for (int i = 0; i < 20; ++i) cycle(m, 40 * kMs);
  // 3x slower: two overruns in a row are a slowdown, not a stall.
  EXPECT_TRUE(cycle(m, 120 * kMs));
  EXPECT_TRUE(cycle(m, 120 * kMs));
  EXPECT_EQ(m.last_event(), DeadlineEvent::kSlowdown);
  EXPECT_EQ(m.step(), 0);
  // Every fourth cycle is a probe; while the board is slow it stays down.
  std::vector<bool> ran;
  for (int i = 0; i < 8; ++i) ran.push_back(cycle(m, 120 * kMs));
  EXPECT_EQ(ran, (std::vector<bool>{false, false, false, true, false, false, false, true}));
  EXPECT_EQ(m.counters().probes, 2u);
  EXPECT_EQ(m.step(), 0);
  // Back to normal: the next probe (at most four cycles on) recovers.
  int back_after = 0;
  while (!cycle(m, 40 * kMs) && back_after < 10) ++back_after;
  EXPECT_LE(back_after, 3);
  EXPECT_EQ(m.last_event(), DeadlineEvent::kRecovered);
  EXPECT_EQ(m.step(), 1);
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(cycle(m, 40 * kMs));
  EXPECT_EQ(m.counters().slowdowns, 1u);
  EXPECT_EQ(m.counters().recoveries, 1u);
}

TEST(DeadlineMonitor, ASlowdownAtALargeSizeHoldsTheModelToTheNextSmaller) {
  DeadlineMonitor m(100 * kMs, 3);  // sizes 16, 64, 256, say
  for (int i = 0; i < 5; ++i) cycle(m, 40 * kMs, 0, 2);
  cycle(m, 120 * kMs, 0, 2);
  cycle(m, 120 * kMs, 0, 2);
  EXPECT_EQ(m.step(), 2);
  const ModelPlan held = m.plan(0);
  EXPECT_TRUE(held.run);
  EXPECT_EQ(held.size_cap, 1);
  // Held: the model runs every cycle (counted), probing the unheld size every fourth.
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(cycle(m, 30 * kMs, 0, 1, true));
  EXPECT_EQ(m.counters().held_smaller, 3u);
  const ModelPlan probe = m.plan(0);
  EXPECT_TRUE(probe.probe);
  EXPECT_EQ(probe.size_cap, -1);
  m.record_model_run(probe, {0, 40 * kMs, true, 2, false});
  EXPECT_EQ(m.step(), 3);
  EXPECT_EQ(m.last_event(), DeadlineEvent::kRecovered);
}

TEST(DeadlineMonitor, AHoldThatCutsNoAgentIsLiftedAtOnce) {
  DeadlineMonitor m(100 * kMs, 4);
  for (int i = 0; i < 5; ++i) cycle(m, 40 * kMs, 0, 0);
  cycle(m, 120 * kMs, 0, 0);
  cycle(m, 120 * kMs, 0, 0);
  EXPECT_EQ(m.step(), 0);  // the smallest size was too slow: the fallback
  for (int i = 0; i < 3; ++i) EXPECT_FALSE(cycle(m, 0));
  const ModelPlan probe = m.plan(0);
  EXPECT_EQ(probe.size_cap, 0);
  m.record_model_run(probe, {0, 40 * kMs, true, 0, false});
  EXPECT_EQ(m.step(), 4);
}

TEST(DeadlineMonitor, ALongSlowdownProbesLessOften) {
  DeadlinePolicy policy;
  policy.long_after = 10;
  DeadlineMonitor m(100 * kMs, 1, policy);
  cycle(m, 120 * kMs);
  cycle(m, 120 * kMs);
  int runs = 0;
  for (int i = 0; i < 40; ++i) runs += cycle(m, 120 * kMs);
  EXPECT_EQ(runs, 10);  // every fourth
  EXPECT_EQ(m.probe_interval(), 16);
  runs = 0;
  for (int i = 0; i < 64; ++i) runs += cycle(m, 120 * kMs);
  EXPECT_EQ(runs, 4);
}

TEST(DeadlineMonitor, RetriesTheModelWhenTheEstimateKeepsSkippingIt) {
  DeadlineMonitor m(100 * kMs);
  cycle(m, 90 * kMs);  // in time, but 90 * 1.2 leaves no room for the next
  for (int i = 0; i < 3; ++i) EXPECT_FALSE(cycle(m, 90 * kMs));
  EXPECT_TRUE(m.plan(0).probe);
  EXPECT_TRUE(cycle(m, 20 * kMs));  // the load passed: the probe restarts the estimate
  EXPECT_EQ(m.model_estimate_ns(), 24 * kMs);
  EXPECT_TRUE(cycle(m, 20 * kMs));
}

TEST(DeadlineMonitor, CountsOverruns) {
  DeadlineMonitor m(100);
  m.record_cycle(100);
  m.record_cycle(101);
  m.record_skip();
  EXPECT_EQ(m.counters().overruns, 1u);
  EXPECT_EQ(m.counters().fallback_cycles, 1u);
}

TEST(DeadlineMonitor, PlanningAndRecordingDoNotAllocate) {
  DeadlineMonitor m(100 * kMs, 4);
  uint64_t allocations = 0;
  {
    testing::CountAllocations scope;
    for (int i = 0; i < 1000; ++i) cycle(m, (i % 7 == 0 ? 130 : 30) * kMs, 0, i % 4);
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0u);
}

}  // namespace
}  // namespace i2x::runtime
