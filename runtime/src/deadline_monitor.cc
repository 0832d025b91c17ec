#include "i2x/runtime/deadline_monitor.h"

#include <algorithm>

namespace i2x::runtime {

DeadlineMonitor::DeadlineMonitor(int64_t deadline_ns, double margin)
    : deadline_ns_(deadline_ns), margin_(margin) {}

int64_t DeadlineMonitor::model_estimate_ns() const {
  const int n = std::min(recorded_, kWindow);
  int64_t slowest = 0;
  for (int i = 0; i < n; ++i) slowest = std::max(slowest, recent_[static_cast<size_t>(i)]);
  return static_cast<int64_t>(static_cast<double>(slowest) * margin_);
}

bool DeadlineMonitor::model_fits(int64_t elapsed_ns) const {
  // The first cycle has no estimate and runs the model: that run is the measurement.
  return elapsed_ns + model_estimate_ns() <= deadline_ns_;
}

void DeadlineMonitor::record_model_run(int64_t model_ns) {
  recent_[static_cast<size_t>(recorded_ % kWindow)] = model_ns;
  ++recorded_;
  ++counters_.model_cycles;
}

void DeadlineMonitor::record_cycle(int64_t cycle_ns) {
  if (cycle_ns > deadline_ns_) ++counters_.overruns;
}

}  // namespace i2x::runtime
