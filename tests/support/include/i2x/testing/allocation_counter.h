// Counts heap allocations made through global operator new and malloc while a
// scope is active, so a test can prove that a cycle allocates nothing.
// Link `i2x_allocation_counter` into the test binary: it replaces the global
// allocation functions for the whole program.
#pragma once

#include <cstdint>

// 1 when ASan or TSan own malloc (GCC's and clang's spellings): then only
// operator new is counted, since malloc cannot be replaced under them.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define I2X_HAS_SANITIZER 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define I2X_HAS_SANITIZER 1
#endif
#endif
#ifndef I2X_HAS_SANITIZER
#define I2X_HAS_SANITIZER 0
#endif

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
