#include "i2x/testing/allocation_counter.h"

#include <atomic>
#include <cstdlib>
#include <new>

namespace i2x::testing {
namespace {

std::atomic<uint64_t> g_count{0};
std::atomic<int> g_depth{0};

void note() {
  if (g_depth.load(std::memory_order_relaxed) > 0) g_count.fetch_add(1, std::memory_order_relaxed);
}

// Without sanitizers, malloc itself is replaced (below) and counts; operator
// new goes through it. Sanitizers own malloc, so then only operator new counts.
#if I2X_HAS_SANITIZER
constexpr bool kMallocCounts = false;
#else
constexpr bool kMallocCounts = true;
#endif

void* allocate(std::size_t size) {
  if (!kMallocCounts) note();
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}

void* allocate_aligned(std::size_t size, std::align_val_t align) {
  if (!kMallocCounts) note();
  const auto a = static_cast<std::size_t>(align);
  if (void* p = std::aligned_alloc(a, (size + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}

}  // namespace

void count_malloc() { note(); }
uint64_t allocation_count() { return g_count.load(); }

CountAllocations::CountAllocations() : start_(g_count.load()) { g_depth.fetch_add(1); }
CountAllocations::~CountAllocations() { g_depth.fetch_sub(1); }
uint64_t CountAllocations::count() const { return g_count.load() - start_; }

}  // namespace i2x::testing

// Replacements of the global allocation functions ([new.delete]). The
// non-throwing forms too: the standard library forwards them to these, but a
// sanitizer runtime replaces them itself, so its nothrow new (std::stable_sort's
// temporary buffer) would be freed by this file's delete: ASan's
// alloc-dealloc-mismatch.
void* operator new(std::size_t size) { return i2x::testing::allocate(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return i2x::testing::allocate(size);
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t& tag) noexcept {
  return operator new(size, tag);
}
void* operator new(std::size_t size, std::align_val_t a, const std::nothrow_t&) noexcept {
  try {
    return i2x::testing::allocate_aligned(size, a);
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, std::align_val_t a, const std::nothrow_t& tag) noexcept {
  return operator new(size, a, tag);
}
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void* operator new[](std::size_t size) { return i2x::testing::allocate(size); }
void* operator new(std::size_t size, std::align_val_t a) {
  return i2x::testing::allocate_aligned(size, a);
}
void* operator new[](std::size_t size, std::align_val_t a) {
  return i2x::testing::allocate_aligned(size, a);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

#if !I2X_HAS_SANITIZER
// glibc's own entry points, so C code (and Eigen's aligned_malloc) is counted too.
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);

void* malloc(std::size_t size) {
  i2x::testing::count_malloc();
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) {
  i2x::testing::count_malloc();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) {
  i2x::testing::count_malloc();
  return __libc_realloc(p, size);
}
void* aligned_alloc(std::size_t align, std::size_t size) {
  i2x::testing::count_malloc();
  return __libc_memalign(align, size);
}
int posix_memalign(void** out, std::size_t align, std::size_t size) {
  i2x::testing::count_malloc();
  void* p = __libc_memalign(align, size);
  if (!p) return 12;  // ENOMEM
  *out = p;
  return 0;
}
}
#endif
