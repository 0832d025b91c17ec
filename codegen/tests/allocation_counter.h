// Counts heap allocations (operator new in every form, and malloc, calloc,
// realloc, aligned_alloc, posix_memalign outside ASan) between start and stop.
#pragma once

namespace i2x::testing {

void start_counting_allocations();
// Returns the allocations made since start_counting_allocations().
long stop_counting_allocations();

}  // namespace i2x::testing
