// Requantization of the integer path: int32 accumulators to int8 / int16
// outputs by one fixed-point multiplier per channel (or one per tensor), the
// rescale of int8 / int16 tensors between scales, and the float <-> integer
// conversions at the model's boundary. Rounding as q_fixedpoint.h says
// (double rounding, ties up); results saturate to the symmetric range.
#pragma once

#include <cmath>
#include <cstdint>

#include "i2x/kernels/q_fixedpoint.h"

namespace i2x::kernels {

// y[o, c] = saturate_symmetric<T>(multiply_by_quantized_multiplier(x[o, c],
// m[c * m_stride])) over x viewed as [outer, channels]: m_stride 1 for one
// multiplier per channel, 0 for one per tensor.
template <class T>
void q_requantize(int64_t outer, int64_t channels, const int32_t* x, const QuantizedMultiplier* m,
                  int64_t m_stride, T* y) {
  for (int64_t o = 0; o < outer; ++o) {
    for (int64_t c = 0; c < channels; ++c) {
      const int64_t i = o * channels + c;
      y[i] = saturate_symmetric<T>(multiply_by_quantized_multiplier(x[i], m[c * m_stride]));
    }
  }
}

// y = saturate_symmetric<TOut>(multiply_small_by_quantized_multiplier(x, m)):
// the int16 <-> int8 (or same-type) rescale, m = scale_x / scale_y, within
// 0.5 + 2^-16 units of x * m before the saturation.
template <class TIn, class TOut>
void q_rescale(int64_t n, const TIn* x, QuantizedMultiplier m, TOut* y) {
  for (int64_t i = 0; i < n; ++i) {
    y[i] = saturate_symmetric<TOut>(multiply_small_by_quantized_multiplier(int32_t{x[i]}, m));
  }
}

// The model's input boundary, the one float step of the fixed-point path:
// y = saturate_symmetric<T>(nearbyint(x * inv_scale)), ties to even (the
// default rounding mode). One IEEE multiplication and one rounding to an
// integer give the same bits on every IEEE-754 target (the product has no
// other operation to be contracted with). NaN gives 0; NaN, +-inf and values
// that would round beyond the range saturate and are counted in the return
// value.
template <class T>
int64_t q_quantize(int64_t n, const float* x, float inv_scale, T* y) {
  constexpr float kLimit = static_cast<float>(kQMax<T>) + 0.5f;  // exact in float
  int64_t saturated = 0;
  for (int64_t i = 0; i < n; ++i) {
    const float v = x[i] * inv_scale;
    if (!(v > -kLimit && v < kLimit)) {  // would round beyond the range; NaN lands here too
      ++saturated;
      y[i] = std::isnan(v) ? T{0} : static_cast<T>(v > 0 ? kQMax<T> : -kQMax<T>);
      continue;
    }
    y[i] = static_cast<T>(std::nearbyint(v));
  }
  return saturated;
}

// A 0/1 mask at the input boundary: y = (x >= 0.5f) ? 1 : 0 (NaN gives 0),
// one IEEE comparison, the same bits everywhere. Values other than exactly
// 0 or 1 (NaN, inf, 0.3, 7) are counted in the return value: the float
// model would weigh them, the fixed-point model cannot.
inline int64_t q_mask_from_float(int64_t n, const float* x, uint8_t* y) {
  int64_t odd = 0;
  for (int64_t i = 0; i < n; ++i) {
    const float v = x[i];
    odd += (v == 0.0f || v == 1.0f) ? 0 : 1;
    y[i] = v >= 0.5f ? uint8_t{1} : uint8_t{0};
  }
  return odd;
}

// The output boundary: y = x * scale, one IEEE multiplication (exact for
// int8 / int16 x, one rounding for the product: the same bits everywhere).
template <class T>
void q_dequantize(int64_t n, const T* x, float scale, float* y) {
  for (int64_t i = 0; i < n; ++i) y[i] = static_cast<float>(x[i]) * scale;
}

}  // namespace i2x::kernels
