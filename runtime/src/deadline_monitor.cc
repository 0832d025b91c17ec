#include "i2x/runtime/deadline_monitor.h"

#include <algorithm>
#include <functional>

namespace i2x::runtime {

const char* to_string(DeadlineEvent event) {
  switch (event) {
    case DeadlineEvent::kNone:
      return "none";
    case DeadlineEvent::kStall:
      return "stall";
    case DeadlineEvent::kSlowdown:
      return "slowdown";
    case DeadlineEvent::kRecovered:
      return "recovered";
  }
  return "?";
}

DeadlineMonitor::DeadlineMonitor(int64_t deadline_ns, int steps, DeadlinePolicy policy)
    : deadline_ns_(deadline_ns),
      steps_(std::clamp(steps, 1, kMaxSteps)),
      policy_(policy),
      step_(steps_) {
  policy_.slowdown_after = std::max(policy_.slowdown_after, 1);
  policy_.probe_every = std::max(policy_.probe_every, 1);
  policy_.probe_every_long = std::max(policy_.probe_every_long, policy_.probe_every);
}

int64_t DeadlineMonitor::model_estimate_ns() const {
  if (recorded_ == 0) return 0;
  // The (k+1)-th slowest sample: one outlier in a short window, an eighth of
  // a full one, never moves the estimate.
  std::array<int64_t, kWindow> sorted = recent_;
  const auto n = static_cast<size_t>(recorded_);
  const size_t k = n >= 2 ? std::max<size_t>(1, n / 8) : 0;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(k),
                   sorted.begin() + static_cast<std::ptrdiff_t>(n), std::greater<>());
  return static_cast<int64_t>(static_cast<double>(sorted[k]) * policy_.margin);
}

int DeadlineMonitor::probe_interval() const {
  return failed_probes_ >= policy_.long_after ? policy_.probe_every_long : policy_.probe_every;
}

bool DeadlineMonitor::fits(int64_t elapsed_ns, int64_t model_ns, double margin) const {
  return static_cast<double>(elapsed_ns) + static_cast<double>(model_ns) * margin <=
         static_cast<double>(deadline_ns_);
}

ModelPlan DeadlineMonitor::plan(int64_t elapsed_ns) const {
  ModelPlan p;
  const bool degraded = step_ < steps_ || since_probe_ > 0;
  if (degraded && since_probe_ >= probe_interval() - 1) {
    p.run = p.probe = true;
    p.step = std::min(step_ + 1, steps_);
    p.size_cap = cap_of(p.step);
    return p;
  }
  p.step = step_;
  p.size_cap = cap_of(step_);
  // No sample yet (start-up, a new step): the run is the measurement.
  p.run = step_ > 0 && (recorded_ == 0 || elapsed_ns + model_estimate_ns() <= deadline_ns_);
  return p;
}

void DeadlineMonitor::add_sample(int64_t sample_ns) {
  recent_[static_cast<size_t>(next_)] = sample_ns;
  next_ = (next_ + 1) % kWindow;
  recorded_ = std::min(recorded_ + 1, kWindow);
}

void DeadlineMonitor::restart_estimate(int64_t sample_ns) {
  recorded_ = 0;
  next_ = 0;
  add_sample(sample_ns);
}

void DeadlineMonitor::record_model_run(const ModelPlan& plan, const ModelRun& run) {
  last_event_ = DeadlineEvent::kNone;
  ++counters_.model_cycles;
  if (plan.step < steps_ && run.hold_binds) ++counters_.held_smaller;
  if (plan.probe) {
    record_probe(plan, run);
    return;
  }
  since_probe_ = step_ < steps_ ? since_probe_ + 1 : 0;
  if (!fits(run.elapsed_ns, run.model_ns, 1.0)) {
    ++counters_.slow_runs;
    last_slow_ns_ = run.model_ns;
    if (++slow_in_a_row_ >= policy_.slowdown_after) step_down(run.size_ran);
    return;
  }
  if (slow_in_a_row_ > 0) {
    ++counters_.stalls;
    last_event_ = DeadlineEvent::kStall;
  }
  slow_in_a_row_ = 0;
  if (run.predicted) add_sample(run.model_ns);
}

void DeadlineMonitor::record_probe(const ModelPlan& plan, const ModelRun& run) {
  ++counters_.probes;
  since_probe_ = 0;
  slow_in_a_row_ = 0;
  if (!run.predicted) return;  // declined (no agents): nothing learnt, try again later
  if (fits(run.elapsed_ns, run.model_ns, policy_.margin)) {
    // A hold that left no agent out this cycle says nothing about the larger
    // sizes' time but costs nothing either: lift it altogether.
    step_ = plan.size_cap >= 0 && !run.hold_binds ? steps_ : plan.step;
    restart_estimate(run.model_ns);
    failed_probes_ = 0;
    ++counters_.recoveries;
    last_event_ = DeadlineEvent::kRecovered;
    return;
  }
  ++failed_probes_;
  if (!fits(run.elapsed_ns, run.model_ns, 1.0)) {
    ++counters_.slow_runs;
    last_slow_ns_ = run.model_ns;
  } else if (plan.step == step_) {
    add_sample(run.model_ns);  // in time, at the step it measures
  }
}

void DeadlineMonitor::step_down(int size_ran) {
  ++counters_.slowdowns;
  last_event_ = DeadlineEvent::kSlowdown;
  slow_in_a_row_ = 0;
  since_probe_ = 0;
  failed_probes_ = 0;
  recorded_ = 0;
  next_ = 0;
  // The next smaller size than the one that was too slow; none: the fallback.
  step_ = std::clamp(size_ran, 0, step_ - 1);
}

void DeadlineMonitor::record_skip() {
  last_event_ = DeadlineEvent::kNone;
  ++counters_.fallback_cycles;
  ++since_probe_;
}

void DeadlineMonitor::record_cycle(int64_t cycle_ns) {
  if (cycle_ns > deadline_ns_) ++counters_.overruns;
}

}  // namespace i2x::runtime
