// Encode + fragment and receive run in the 10 Hz cycle: after start-up they
// must not touch the heap.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "i2x/payload/prediction_encoder.h"
#include "i2x/payload/prediction_receiver.h"
#include "i2x/testing/allocation_counter.h"
#include "test_frames.h"

namespace i2x::payload {
namespace {

TEST(PayloadAllocations, CounterSeesAnAllocation) {
  long seen = 0;
  {
    ::i2x::testing::CountAllocations window;
    auto* p = new int(3);
    seen = static_cast<long>(window.count());
    delete p;
  }
  EXPECT_EQ(seen, 1);  // the window works, so a zero below means something
}

// 256 agents into a budget that forces every detail level and drops, in
// each coding (Curve agents are about 4x smaller, so its budget is too).
void encode_allocates_nothing(PathCoding coding, int budget_fragments) {
  const auto agents = testing::example_agents(256, 6, 50, 0.1f);
  const io::SignalSnapshot signal = testing::example_signal();
  EncoderConfig config;
  config.coding = coding;
  config.cycle_byte_budget = static_cast<size_t>(budget_fragments) * 1200;
  PredictionEncoder encoder(config);
  EncodeStats stats;
  long during = -1;
  const auto start = std::chrono::steady_clock::now();
  constexpr int kCycles = 20;
  {
    ::i2x::testing::CountAllocations window;
    for (uint32_t cycle = 0; cycle < kCycles; ++cycle) {
      encoder.encode(testing::example_frame(agents, &signal, cycle, 6), &stats);
    }
    during = static_cast<long>(window.count());
  }
  const std::chrono::duration<double, std::milli> elapsed =
      std::chrono::steady_clock::now() - start;
  std::printf("[encode] %s, 256 agents, K=6, T_f=50, budget %d x 1200 B: %.2f ms per cycle\n",
              path_coding_name(coding), budget_fragments, elapsed.count() / kCycles);
  EXPECT_EQ(during, 0);
  EXPECT_GT(stats.fragments, 1);
  EXPECT_GT(stats.agents_dropped, 0);
  EXPECT_GT(stats.agents_at_level[0], 0);
  EXPECT_GT(stats.agents_at_level[3], 0);
}

TEST(PayloadAllocations, EncodeAndFragmentAllocateNothingAfterStartUp) {
  encode_allocates_nothing(PathCoding::kModes, 32);
}

TEST(PayloadAllocations, CurveEncodeAllocatesNothingAfterStartUp) {
  encode_allocates_nothing(PathCoding::kCurve, 8);
}

TEST(PayloadAllocations, ReceiveAndReassembleAllocateNothingAfterStartUp) {
  const auto agents = testing::example_agents(60, 6, 50, 0.1f);
  EncoderConfig config;
  config.cycle_byte_budget = 64 * 1200;
  PredictionEncoder encoder(config);
  size_t delivered = 0;
  PredictionReceiver receiver(
      {.max_agents = 64}, [&delivered](const ReceivedCycle& c) { delivered += c.agents.size(); });
  long during = -1;
  {
    ::i2x::testing::CountAllocations window;
    for (uint32_t cycle = 0; cycle < 5; ++cycle) {
      encoder.encode(testing::example_frame(agents, nullptr, cycle, 6), nullptr);
      for (int f = 0; f < encoder.fragment_count(); ++f) {
        receiver.accept(encoder.fragment(f), cycle * 100'000'000ll);
        receiver.accept(encoder.fragment(f), cycle * 100'000'000ll);  // duplicate path too
      }
    }
    during = static_cast<long>(window.count());
  }
  EXPECT_EQ(during, 0);
  EXPECT_EQ(delivered, 5 * agents.size());
}

}  // namespace
}  // namespace i2x::payload
