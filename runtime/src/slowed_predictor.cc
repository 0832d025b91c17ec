#include "i2x/runtime/slowed_predictor.h"

#include <cerrno>
#include <cstdlib>
#include <utility>

namespace i2x::runtime {

SlowedPredictor::SlowedPredictor(Predictor* inner, CycleClock* clock,
                                 std::vector<Slowdown> slowdowns, int64_t nominal_ns)
    : inner_(inner), clock_(clock), slowdowns_(std::move(slowdowns)), nominal_ns_(nominal_ns) {}

bool SlowedPredictor::predict(const PredictionRequest& request,
                              std::span<payload::AgentPrediction> out,
                              std::span<float> scene_probabilities) {
  const int64_t start = clock_->now_ns();
  clock_->pass(nominal_ns_);
  const bool ok = inner_->predict(request, out, scene_probabilities);
  const int64_t took = clock_->now_ns() - start;
  for (const Slowdown& s : slowdowns_) {
    if (cycle_ < s.first || cycle_ > s.last) continue;
    const auto more = static_cast<int64_t>(static_cast<double>(took) * (s.factor - 1.0));
    clock_->pass(more + s.extra_ns);
    ++runs_slowed_;
  }
  return ok;
}

bool parse_stall(const char* text, Slowdown* out) {
  char* end = nullptr;
  errno = 0;
  const unsigned long long cycle = std::strtoull(text, &end, 10);
  if (end == text || *end != ':' || errno != 0 || text[0] == '-') return false;
  const char* ms_text = end + 1;
  const long long ms = std::strtoll(ms_text, &end, 10);
  if (end == ms_text || *end != '\0' || errno != 0 || ms < 0 || ms > 60'000) return false;
  *out = stall_at(cycle, ms);
  return true;
}

}  // namespace i2x::runtime
