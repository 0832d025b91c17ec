// For allocation tests: a binary that links allocation_counter.cc has its
// global operator new replaced, and counts every allocation made while a
// CountingWindow is open.
#pragma once

namespace i2x::payload::testing {

class CountingWindow {
 public:
  CountingWindow();
  ~CountingWindow();
  CountingWindow(const CountingWindow&) = delete;
  CountingWindow& operator=(const CountingWindow&) = delete;
  long allocations() const;
};

}  // namespace i2x::payload::testing
