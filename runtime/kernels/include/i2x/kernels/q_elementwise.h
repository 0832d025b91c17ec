// Elementwise integer kernels of the fixed-point path with requantization
// where the scales differ: broadcasting Add (and Sub), Mul, and a Concat
// operand with a rescale. Gather, Concat between equal scales, Transpose,
// Slice and the other data movement are the dtype-generic templates of
// gather.h and copy.h, instantiated for int8_t / int16_t.
#pragma once

#include <algorithm>
#include <cstdint>

#include "i2x/kernels/binary.h"
#include "i2x/kernels/q_fixedpoint.h"
#include "i2x/kernels/shape.h"

namespace i2x::kernels {

// y = saturate(M_out(M_a(a * 2^L) + M_b(b * 2^L))), M_* =
// multiply_by_quantized_multiplier (double rounding, ties up): TFLM's Add.
// Both operands are first brought, with L bits of headroom, to the common
// scale 2 max(s_a, s_b) / 2^L (M_a, M_b <= 1/2, so each term is below 2^29 and
// their sum below 2^30); M_out = 2 max(s_a, s_b) / (2^L s_y). L = 20 for
// int8 operands, 15 if either is int16 (|x| * 2^L < 2^30). Sub is Add with
// b's multiplier negated (q_add_params(..., subtract = true)).
struct QAdd {
  int32_t left_shift = 0;
  QuantizedMultiplier a, b, out;
};

// GENERATION TIME ONLY.
template <class TA, class TB>
QAdd q_add_params(double scale_a, double scale_b, double scale_y, bool subtract = false) {
  const int shift = (sizeof(TA) > 1 || sizeof(TB) > 1) ? 15 : 20;
  const double twice = 2.0 * std::max(scale_a, scale_b);
  return {shift, quantize_multiplier(scale_a / twice),
          quantize_multiplier((subtract ? -scale_b : scale_b) / twice),
          quantize_multiplier(twice / (static_cast<double>(int64_t{1} << shift) * scale_y))};
}

template <class TY>
inline TY q_add_one(int32_t a, int32_t b, const QAdd& p) {
  // saturating_left_shift: exact for the L of q_add_params.
  const int32_t sa = multiply_by_quantized_multiplier(saturating_left_shift(a, p.left_shift), p.a);
  const int32_t sb = multiply_by_quantized_multiplier(saturating_left_shift(b, p.left_shift), p.b);
  return saturate_symmetric<TY>(
      multiply_by_quantized_multiplier(saturate_symmetric<int32_t>(int64_t{sa} + sb), p.out));
}

// y over the walk (operand 0 a, 1 b), contiguous, as binary() walks.
template <class TA, class TB, class TY>
void q_add(const BroadcastShape& s, const TA* a, const TB* b, const QAdd& p, TY* y) {
  broadcast2(s, a, b, y, [&p](TA x, TB z) { return q_add_one<TY>(int32_t{x}, int32_t{z}, p); });
}

// y = saturate(M(a * b)), M = s_a s_b / s_y: the product is exact in int32
// (|a b| <= 2^30).
struct QMul {
  QuantizedMultiplier out;
};

inline QMul q_mul_params(double scale_a, double scale_b, double scale_y) {
  return {quantize_multiplier(scale_a * scale_b / scale_y)};
}

template <class TA, class TB, class TY>
void q_mul(const BroadcastShape& s, const TA* a, const TB* b, const QMul& p, TY* y) {
  broadcast2(s, a, b, y, [&p](TA x, TB z) {
    return saturate_symmetric<TY>(multiply_by_quantized_multiplier(int32_t{x} * int32_t{z}, p.out));
  });
}

// y = saturate(round_half_away(M(a) / max(b, 1))) for int32 a, b: a masked
// mean (a sum over the kept rows divided by their count). M =
// multiply_by_quantized_multiplier (s_a / (s_b s_y)); the division is exact
// integer arithmetic, |M(a)| + d / 2 < 2^31 + 2^30 in int64.
inline int32_t q_divide_rounded_one(int32_t a, int32_t b, QuantizedMultiplier m) {
  const int64_t t = multiply_by_quantized_multiplier(a, m);
  const int64_t d = b < 1 ? 1 : b;
  const int64_t q = ((t < 0 ? -t : t) + d / 2) / d;
  return static_cast<int32_t>(t < 0 ? -q : q);
}

template <class TY>
void q_divide_rounded(const BroadcastShape& s, const int32_t* a, const int32_t* b,
                      QuantizedMultiplier m, TY* y) {
  broadcast2(s, a, b, y, [m](int32_t x, int32_t z) {
    return saturate_symmetric<TY>(q_divide_rounded_one(x, z, m));
  });
}

// Writes x, viewed as [outer, part], into columns [column, column + part) of
// y viewed as [outer, row], each element rescaled by m (s_x / s_y) as
// q_rescale does and saturated: a Concat operand whose scale is not the
// output's.
template <class TIn, class TOut>
void q_concat_part(int64_t outer, int64_t part, int64_t row, int64_t column, const TIn* x,
                   QuantizedMultiplier m, TOut* y) {
  for (int64_t o = 0; o < outer; ++o) {
    for (int64_t i = 0; i < part; ++i) {
      y[o * row + column + i] = saturate_symmetric<TOut>(
          multiply_small_by_quantized_multiplier(int32_t{x[o * part + i]}, m));
    }
  }
}

}  // namespace i2x::kernels
