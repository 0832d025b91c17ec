// Counts heap allocations made through global operator new and malloc while a
// scope is active, so a test can prove that a cycle allocates nothing.
// Link `i2x_allocation_counter` into the test binary: it replaces the global
// allocation functions for the whole program.
#pragma once

#include <cstdint>

namespace i2x::testing {

// Allocations counted since the process started while counting was enabled.
uint64_t allocation_count();
// Called by the malloc replacement; not for tests.
void count_malloc();

class CountAllocations {
 public:
  CountAllocations();
  ~CountAllocations();
  CountAllocations(const CountAllocations&) = delete;
  CountAllocations& operator=(const CountAllocations&) = delete;
  // Allocations made since this scope began.
  uint64_t count() const;

 private:
  uint64_t start_;
};

}  // namespace i2x::testing
