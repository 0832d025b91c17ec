// Decides, before the model stage of a cycle, whether the model can finish in
// what is left of the cycle's deadline. Its estimate is the slowest model run
// among the last `window` cycles times a safety margin: a cycle that would
// overrun sends the constant-velocity fallback instead, and is counted. A
// model run that overran anyway is counted too, and raises the estimate.
#pragma once

#include <array>
#include <cstdint>

namespace i2x::runtime {

struct DeadlineCounters {
  uint64_t model_cycles = 0;
  uint64_t fallback_cycles = 0;  // skipped the model: it would have overrun
  uint64_t overruns = 0;         // the whole cycle exceeded its deadline
};

class DeadlineMonitor {
 public:
  static constexpr int kWindow = 32;

  DeadlineMonitor(int64_t deadline_ns, double margin = 1.2);

  // `elapsed_ns`: time spent in this cycle before the model stage.
  bool model_fits(int64_t elapsed_ns) const;
  void record_model_run(int64_t model_ns);
  void record_fallback() { ++counters_.fallback_cycles; }
  // Called at the end of every cycle with its total time.
  void record_cycle(int64_t cycle_ns);

  int64_t deadline_ns() const { return deadline_ns_; }
  int64_t model_estimate_ns() const;
  const DeadlineCounters& counters() const { return counters_; }

 private:
  int64_t deadline_ns_;
  double margin_;
  std::array<int64_t, kWindow> recent_{};
  int recorded_ = 0;
  DeadlineCounters counters_;
};

}  // namespace i2x::runtime
