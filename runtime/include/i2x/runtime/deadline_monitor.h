// Decides, before the model stage of every cycle, whether the model runs and
// at which size, and learns from every run. The policy in short (the long form
// and its worst cases: runtime/README.md, "Deadline policy"):
//
// - Estimate. The model's time is a high quantile of its last kWindow runs
//   that finished in time (the slowest eighth of them ignored, at least one
//   once there are two) times a margin. A cycle whose elapsed time plus the
//   estimate exceeds the deadline sends the constant-velocity fallback.
// - Stall or slowdown. A model run that made its cycle overrun is a slow run,
//   never a sample. One slow run followed by one in time is a stall: counted,
//   nothing else changes. `slowdown_after` slow runs in a row are a sustained
//   slowdown: the model is held to the next smaller size it has (the agents
//   beyond it coast at constant velocity), or at its smallest size every cycle
//   falls back to constant velocity.
// - Probes. While degraded (held smaller, falling back, or skipped by the
//   estimate), every `probe_every`-th cycle runs the model one step up. A probe
//   that fits with the margin takes that step and restarts the estimate from
//   itself, so recovery takes at most `probe_every` cycles per step. After
//   `long_after` failed probes in a row the board is taken to be slow for a
//   while, and probes come every `probe_every_long` cycles (fewer overruns).
//
// Steps: 0 is the fallback; 1..steps() the model held to its sizes (a
// predictor with one size has one step); steps() is the model unheld.
// Everything is fixed-size: no allocation, constant time per call.
#pragma once

#include <array>
#include <cstdint>

namespace i2x::runtime {

struct DeadlinePolicy {
  double margin = 1.2;
  int slowdown_after = 2;
  int probe_every = 4;
  int long_after = 150;  // a minute of a slowdown at probe_every 4
  int probe_every_long = 16;
};

struct DeadlineCounters {
  uint64_t model_cycles = 0;     // cycles the model ran (probes included)
  uint64_t fallback_cycles = 0;  // skipped the model: it would have overrun, or degraded
  uint64_t overruns = 0;         // the whole cycle exceeded its deadline
  uint64_t slow_runs = 0;        // model runs that made their cycle overrun
  uint64_t stalls = 0;           // a slow run alone: transient
  uint64_t slowdowns = 0;        // slow runs in a row: stepped down
  uint64_t held_smaller = 0;     // model cycles held to a smaller size
  uint64_t probes = 0;           // model runs while degraded
  uint64_t recoveries = 0;       // probes that fit: stepped up
};

// What the last record_model_run() changed, for the log.
enum class DeadlineEvent { kNone, kStall, kSlowdown, kRecovered };

struct ModelPlan {
  bool run = false;
  bool probe = false;
  int step = 0;
  int size_cap = -1;  // index into the predictor's sizes to hold it to; -1: unheld
};

// What a model run took and did.
struct ModelRun {
  int64_t elapsed_ns = 0;  // of the cycle, before the model stage
  int64_t model_ns = 0;
  bool predicted = true;    // false: it declined (no sample: the model did not run)
  int size_ran = -1;        // index into the predictor's sizes; -1: unknown
  bool hold_binds = false;  // the plan's size cap left agents out this cycle
};

class DeadlineMonitor {
 public:
  static constexpr int kWindow = 16;
  static constexpr int kMaxSteps = 8;

  // `steps`: how many sizes the model can be held to (1 when it has one).
  explicit DeadlineMonitor(int64_t deadline_ns, int steps = 1, DeadlinePolicy policy = {});

  // `elapsed_ns`: time spent in this cycle before the model stage.
  ModelPlan plan(int64_t elapsed_ns) const;
  // After a plan that ran.
  void record_model_run(const ModelPlan& plan, const ModelRun& run);
  // After a plan that did not run.
  void record_skip();
  // At the end of every cycle, with its total time.
  void record_cycle(int64_t cycle_ns);

  int64_t deadline_ns() const { return deadline_ns_; }
  int64_t model_estimate_ns() const;
  int step() const { return step_; }
  int steps() const { return steps_; }
  int probe_interval() const;
  DeadlineEvent last_event() const { return last_event_; }
  // The last slow run's model time (for the log line of a stall or slowdown).
  int64_t last_slow_ns() const { return last_slow_ns_; }
  const DeadlineCounters& counters() const { return counters_; }

 private:
  int cap_of(int step) const { return step >= steps_ ? -1 : step - 1; }
  bool fits(int64_t elapsed_ns, int64_t model_ns, double margin) const;
  void restart_estimate(int64_t sample_ns);
  void add_sample(int64_t sample_ns);
  void record_probe(const ModelPlan& plan, const ModelRun& run);
  void step_down(int size_ran);

  int64_t deadline_ns_;
  int steps_;
  DeadlinePolicy policy_;
  int step_;
  int slow_in_a_row_ = 0;
  int since_probe_ = 0;  // degraded cycles since the last probe
  int failed_probes_ = 0;
  std::array<int64_t, kWindow> recent_{};
  int recorded_ = 0;  // samples in recent_, at most kWindow
  int next_ = 0;
  DeadlineEvent last_event_ = DeadlineEvent::kNone;
  int64_t last_slow_ns_ = 0;
  DeadlineCounters counters_;
};

const char* to_string(DeadlineEvent event);

}  // namespace i2x::runtime
