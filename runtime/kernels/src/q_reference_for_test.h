// An independent reference of q_fixedpoint.h's arithmetic for the integer
// kernels' tests: the same definitions written as exact int64 floor
// divisions (no shift tricks, no shared code with the kernels), so a
// kernel's test compares against the definition rather than against itself.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>

namespace i2x::kernels::qref {

inline constexpr int64_t kInt32Max = std::numeric_limits<int32_t>::max();
inline constexpr int64_t kInt32Min = std::numeric_limits<int32_t>::min();

// floor(x / d) for d > 0.
inline int64_t floor_div(int64_t x, int64_t d) {
  int64_t q = x / d;
  if (x % d != 0 && x < 0) --q;
  return q;
}

inline int64_t pow2(int e) { return int64_t{1} << e; }

inline int64_t clamp(int64_t x, int64_t lo, int64_t hi) { return x < lo ? lo : (x > hi ? hi : x); }

// round(a b / 2^31), ties up; MIN * MIN saturates.
inline int32_t srdhm(int32_t a, int32_t b) {
  if (a == kInt32Min && b == kInt32Min) return static_cast<int32_t>(kInt32Max);
  return static_cast<int32_t>(floor_div(int64_t{a} * b + pow2(30), pow2(31)));
}

// round(x / 2^e), ties up.
inline int32_t rdbpot(int64_t x, int e) {
  if (e == 0) return static_cast<int32_t>(x);
  return static_cast<int32_t>(floor_div(x + pow2(e - 1), pow2(e)));
}

inline int32_t shl_saturated(int32_t x, int s) {
  return static_cast<int32_t>(clamp(int64_t{x} * pow2(s), kInt32Min, kInt32Max));
}

// Double rounding: the left shift saturates, then round(x m / 2^31), then round(/ 2^right).
inline int32_t mbqm(int32_t x, int32_t multiplier, int shift) {
  const int left = shift > 0 ? shift : 0;
  const int right = shift > 0 ? 0 : -shift;
  return rdbpot(srdhm(shl_saturated(x, left), multiplier), right);
}

// The small-input form: h guard bits (as many as keep |x| 2^(left + h) <=
// 2^30 for |x| <= 2^15, at most 15, and the final shift within 31).
inline int32_t mbqm_small(int32_t x, int32_t multiplier, int shift) {
  const int left = shift > 0 ? shift : 0;
  const int right = shift > 0 ? 0 : -shift;
  int h = 15;
  while (h > 0 && (left + h > 15 || right + h > 31)) --h;
  return rdbpot(srdhm(shl_saturated(x, left + h), multiplier), right + h);
}

// The symmetric saturation to [-max, max].
inline int64_t sat(int64_t x, int64_t max) { return clamp(x, -max, max); }

// A measured number (not a bound) in the test's output and XML.
inline void report(const char* name, double value) {
  ::testing::Test::RecordProperty(name, std::to_string(value));
  std::printf("[ measured ] %s = %.6g\n", name, value);
}

}  // namespace i2x::kernels::qref
