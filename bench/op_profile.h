// The generated code's per-op timing hook (I2X_OP_BEGIN / I2X_OP_END), forced
// into a second build of a generated source (-include op_profile.h): each
// kernel call's thread CPU time is summed per call index.
#pragma once

#include <time.h>

#include <cstdint>

namespace i2x::bench {

struct OpTime {
  const char* name = nullptr;
  const char* op = nullptr;
  int64_t ns = 0;
  int64_t calls = 0;
};

constexpr int kMaxOps = 8192;
inline OpTime g_op_times[kMaxOps];
inline int64_t g_op_start = 0;

inline int64_t thread_ns() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<int64_t>(t.tv_sec) * 1000000000 + t.tv_nsec;
}

}  // namespace i2x::bench

#define I2X_OP_BEGIN(index_, name_, op_) (::i2x::bench::g_op_start = ::i2x::bench::thread_ns())
#define I2X_OP_END(index_, name_, op_)                             \
  do {                                                             \
    ::i2x::bench::OpTime& t_ = ::i2x::bench::g_op_times[index_];   \
    t_.name = name_;                                               \
    t_.op = op_;                                                   \
    t_.ns += ::i2x::bench::thread_ns() - ::i2x::bench::g_op_start; \
    ++t_.calls;                                                    \
  } while (0)
