// Per-stage latency samples of the cycle, summarised as p50/p99/max. Storage
// is sized at construction; record() and summary() never allocate. Once full,
// the oldest samples are overwritten (the summary covers the newest window).
#pragma once

#include <cstdint>
#include <vector>

namespace i2x::runtime {

struct LatencySummary {
  uint64_t count = 0;  // samples ever recorded
  int64_t p50_ns = 0;
  int64_t p99_ns = 0;
  int64_t max_ns = 0;  // over every sample ever recorded, not just the window
};

class LatencyRecorder {
 public:
  explicit LatencyRecorder(int window = 4096);
  void record(int64_t ns);
  // Nearest-rank percentiles over the window.
  LatencySummary summary() const;

 private:
  std::vector<int64_t> samples_;
  mutable std::vector<int64_t> scratch_;
  uint64_t count_ = 0;
  int64_t max_ns_ = 0;
};

}  // namespace i2x::runtime
