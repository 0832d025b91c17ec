// Fixed-point arithmetic of the integer path, in the spirit of gemmlowp's
// fixedpoint.h: each helper says in one line what it computes and how it
// rounds. These are the definition of the fixed-point model's bits: a SIMD
// kernel must give exactly these results. The roundings are those of ARM's
// instructions (VQRDMULH, VRSHL / SRSHR, VQSHL), so NEON does each in one
// instruction; x86 reproduces them exactly. No signed overflow anywhere: the
// few 64-bit intermediates are bounded in the comments.
//
// Only quantize_multiplier uses floating point; it runs in the code generator
// (generation time), never inside a run-time kernel.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

namespace i2x::kernels {

// A real multiplier r = multiplier * 2^(shift - 31): multiplier in
// [2^30, 2^31) for r > 0, in (-2^31, -2^30] for r < 0, 0 for r = 0; shift in
// [-31, 30] (positive: a left shift before the multiplication).
struct QuantizedMultiplier {
  int32_t multiplier = 0;
  int32_t shift = 0;
};

// The largest magnitude of the symmetric range of T ([-127, 127] for int8,
// [-32767, 32767] for int16, [-INT32_MAX, INT32_MAX] for int32).
template <class T>
inline constexpr int32_t kQMax = std::numeric_limits<T>::max();

// x clamped to T's symmetric range [-kQMax<T>, kQMax<T>] (saturation, no rounding).
template <class T>
inline T saturate_symmetric(int64_t x) {
  constexpr int64_t kMax = kQMax<T>;
  return static_cast<T>(x > kMax ? kMax : (x < -kMax ? -kMax : x));
}

// round(a * b / 2^31), ties up, same as ARM NEON VQRDMULH: (2ab + 2^31) >> 32;
// the one overflow, INT32_MIN * INT32_MIN, saturates to INT32_MAX.
inline int32_t saturating_rounding_doubling_high_mul(int32_t a, int32_t b) {
  if (a == std::numeric_limits<int32_t>::min() && b == a) {
    return std::numeric_limits<int32_t>::max();
  }
  const int64_t ab = int64_t{a} * b;  // |ab| < 2^62: + 2^30 cannot overflow
  return static_cast<int32_t>((ab + (int64_t{1} << 30)) >> 31);
}

// round(x / 2^e), ties up (toward +inf), same as ARM SRSHR / VRSHL by -e:
// floor((x + 2^(e-1)) / 2^e) computed as (x >> e) + bit e-1 of x, so x near
// INT32_MAX does not overflow. e is clamped to [0, 31]. (gemmlowp's scalar
// RoundingDivideByPOT rounds ties away from zero; NEON and we do not.)
inline int32_t rounding_divide_by_pot(int32_t x, int32_t e) {
  e = e < 0 ? 0 : (e > 31 ? 31 : e);
  if (e == 0) return x;
  return (x >> e) + ((x >> (e - 1)) & 1);
}

// x * 2^s saturated to int32, same as ARM VQSHL by s; s clamped to [0, 31].
inline int32_t saturating_left_shift(int32_t x, int32_t s) {
  s = s < 0 ? 0 : (s > 31 ? 31 : s);
  const int64_t y = int64_t{x} * (int64_t{1} << s);  // |y| <= 2^62
  constexpr int64_t kMax = std::numeric_limits<int32_t>::max();
  constexpr int64_t kMin = std::numeric_limits<int32_t>::min();
  return static_cast<int32_t>(y > kMax ? kMax : (y < kMin ? kMin : y));
}

// x * m.multiplier * 2^(m.shift - 31) by DOUBLE rounding:
// rounding_divide_by_pot(SRDHM(saturating_left_shift(x, max(shift, 0)),
// multiplier), max(-shift, 0)), i.e. VQSHL, VQRDMULH, VRSHL on NEON. Each step
// rounds half up; the result is within one unit of x * r correctly rounded.
inline int32_t multiply_by_quantized_multiplier(int32_t x, QuantizedMultiplier m) {
  const int32_t left = m.shift > 0 ? m.shift : 0;
  const int32_t right = m.shift > 0 ? 0 : -m.shift;
  return rounding_divide_by_pot(
      saturating_rounding_doubling_high_mul(saturating_left_shift(x, left), m.multiplier), right);
}

// The headroom multiply_small_by_quantized_multiplier gives x: as many bits
// (up to 15) as keep |x| * 2^(left + h) <= 2^30 for |x| <= 2^15 and the
// final shift within 31.
inline int32_t small_multiplier_headroom(QuantizedMultiplier m) {
  const int32_t left = m.shift > 0 ? m.shift : 0;
  const int32_t right = m.shift > 0 ? 0 : -m.shift;
  int32_t h = 15 - left < 31 - right ? 15 - left : 31 - right;
  return h < 0 ? 0 : h;
}

// x * m for an int8 / int16 x (|x| <= 2^15) with h = small_multiplier_headroom(m)
// guard bits: rounding_divide_by_pot(SRDHM(saturating_left_shift(x,
// max(shift, 0) + h), multiplier), max(-shift, 0) + h), the same three
// instructions as multiply_by_quantized_multiplier. The first rounding is
// then 2^-h units fine, so the result is within 0.5 + 2^-(h+1) units of
// x * r (h = 15 for every multiplier of 2^-16 to 1), where the plain
// double rounding of an int16 errs by up to a whole unit.
inline int32_t multiply_small_by_quantized_multiplier(int32_t x, QuantizedMultiplier m) {
  const int32_t h = small_multiplier_headroom(m);
  const int32_t left = m.shift > 0 ? m.shift : 0;
  const int32_t right = m.shift > 0 ? 0 : -m.shift;
  return rounding_divide_by_pot(
      saturating_rounding_doubling_high_mul(saturating_left_shift(x, left + h), m.multiplier),
      right + h);
}

// GENERATION TIME ONLY (uses double). The QuantizedMultiplier nearest to
// `real`: frexp(real) = q * 2^e with |q| in [0.5, 1), multiplier =
// q * 2^31 rounded half away from zero (std::llround; q * 2^31 is exact in
// double), halved with e + 1 when it rounds to +-2^31; shift = e. A real
// below 2^-32 in magnitude (shift < -31), zero or not finite gives {0, 0};
// one of 2^30 or more saturates to {+-INT32_MAX, 30}. quant/ mirrors this.
inline QuantizedMultiplier quantize_multiplier(double real) {
  if (real == 0.0 || !std::isfinite(real)) return {};
  int e = 0;
  const double q = std::frexp(real, &e);
  int64_t m = std::llround(q * 2147483648.0);
  if (m == (int64_t{1} << 31) || m == -(int64_t{1} << 31)) {
    m /= 2;
    ++e;
  }
  if (e < -31) return {};
  if (e > 30) {
    constexpr int32_t kMax = std::numeric_limits<int32_t>::max();
    return {real > 0 ? kMax : -kMax, 30};
  }
  return {static_cast<int32_t>(m), e};
}

}  // namespace i2x::kernels
