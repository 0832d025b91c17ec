// The clock the cycle measures its stages and its deadline with. Production
// uses the monotonic clock; tests inject a manual one and let time pass at will
// (a stall, a slow model), so a deadline test is deterministic on any host.
#pragma once

#include <cstdint>

namespace i2x::runtime {

class CycleClock {
 public:
  virtual ~CycleClock() = default;
  virtual int64_t now_ns() = 0;
  // Lets `ns` pass: sleeps on a real clock, advances a manual one. For test
  // tools (stall injection) only; the cycle itself never calls it.
  virtual void pass(int64_t ns) = 0;
};

// std::chrono::steady_clock.
class SteadyClock final : public CycleClock {
 public:
  int64_t now_ns() override;
  void pass(int64_t ns) override;
};
// One shared instance (it has no state).
SteadyClock* steady_clock();

// Time stands still until a test passes some.
class ManualClock final : public CycleClock {
 public:
  int64_t now_ns() override { return now_ns_; }
  void pass(int64_t ns) override { now_ns_ += ns > 0 ? ns : 0; }

 private:
  int64_t now_ns_ = 0;
};

}  // namespace i2x::runtime
