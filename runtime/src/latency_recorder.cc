#include "i2x/runtime/latency_recorder.h"

#include <algorithm>

namespace i2x::runtime {

LatencyRecorder::LatencyRecorder(int window)
    : samples_(static_cast<size_t>(std::max(window, 1))),
      scratch_(static_cast<size_t>(std::max(window, 1))) {}

void LatencyRecorder::record(int64_t ns) {
  samples_[count_ % samples_.size()] = ns;
  ++count_;
  max_ns_ = std::max(max_ns_, ns);
}

LatencySummary LatencyRecorder::summary() const {
  LatencySummary s;
  s.count = count_;
  s.max_ns = max_ns_;
  const size_t n = std::min<uint64_t>(count_, samples_.size());
  if (n == 0) return s;
  std::copy_n(samples_.begin(), n, scratch_.begin());
  const auto rank = [&](double q) {
    // Nearest rank: the smallest sample with at least q of the window at or below it.
    size_t k = static_cast<size_t>(q * static_cast<double>(n) + 0.999999);
    k = std::clamp<size_t>(k, 1, n) - 1;
    std::nth_element(scratch_.begin(), scratch_.begin() + static_cast<std::ptrdiff_t>(k),
                     scratch_.begin() + static_cast<std::ptrdiff_t>(n));
    return scratch_[k];
  };
  s.p50_ns = rank(0.50);
  s.p99_ns = rank(0.99);
  return s;
}

}  // namespace i2x::runtime
