// Stall and slowdown injection, for tests and the replay's --inject-stall: a
// predictor wrapper that makes the model slow on given cycles by letting time
// pass on a clock (a ManualClock in unit tests, so their timing is exact; the
// steady clock in an end-to-end replay, where it sleeps). The cycle and the
// model run their production code; only this wrapper sits between them.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "i2x/runtime/cycle_clock.h"
#include "i2x/runtime/predictor.h"

namespace i2x::runtime {

// Over cycles [first, last]: every model run takes `factor` times its own
// time (plus `nominal_ns`, see below) and then `extra_ns` more.
struct Slowdown {
  uint64_t first = 0;
  uint64_t last = 0;
  double factor = 1.0;
  int64_t extra_ns = 0;
};

// One stall of `ms` on cycle `cycle`.
inline Slowdown stall_at(uint64_t cycle, int64_t ms) { return {cycle, cycle, 1.0, ms * 1'000'000}; }

class SlowedPredictor final : public Predictor {
 public:
  // `nominal_ns`: time every run takes before the inner predictor's own (on a
  // ManualClock the inner one takes none). Start-up only: it allocates.
  SlowedPredictor(Predictor* inner, CycleClock* clock, std::vector<Slowdown> slowdowns,
                  int64_t nominal_ns = 0);

  // The cycle the next runs belong to (the caller's loop counter).
  void set_cycle(uint64_t cycle) { cycle_ = cycle; }
  uint64_t runs_slowed() const { return runs_slowed_; }

  const char* name() const override { return inner_->name(); }
  int num_modes() const override { return inner_->num_modes(); }
  int future_steps() const override { return inner_->future_steps(); }
  bool predict(const PredictionRequest& request, std::span<payload::AgentPrediction> out,
               std::span<float> scene_probabilities) override;
  std::span<const int> sizes() const override { return inner_->sizes(); }
  void hold_to_size(int index) override { inner_->hold_to_size(index); }
  int last_size() const override { return inner_->last_size(); }

 private:
  Predictor* inner_;
  CycleClock* clock_;
  std::vector<Slowdown> slowdowns_;
  int64_t nominal_ns_;
  uint64_t cycle_ = 0;
  uint64_t runs_slowed_ = 0;
};

// Parses "CYCLE:MS" (a stall) for --inject-stall; false on anything else.
bool parse_stall(const char* text, Slowdown* out);

}  // namespace i2x::runtime
