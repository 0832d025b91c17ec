#include "i2x/runtime/cycle_clock.h"

#include <chrono>
#include <thread>

namespace i2x::runtime {

int64_t SteadyClock::now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void SteadyClock::pass(int64_t ns) {
  if (ns > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(ns));
}

SteadyClock* steady_clock() {
  static SteadyClock clock;
  return &clock;
}

}  // namespace i2x::runtime
