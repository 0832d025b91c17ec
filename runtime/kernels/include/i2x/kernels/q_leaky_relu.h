// Integer LeakyReLU (TFLM's form): y = x * (scale_x / scale_y) for x >= 0 and
// x * (alpha * scale_x / scale_y) for x < 0, each side by its own
// QuantizedMultiplier (multiply_small_by_quantized_multiplier: double
// rounding with 15 guard bits, ties up, within 0.5 + 2^-16 units), saturated
// to TOut's symmetric range. Input and output may differ in type and scale.
#pragma once

#include <cstdint>

#include "i2x/kernels/q_fixedpoint.h"

namespace i2x::kernels {

struct QLeakyRelu {
  QuantizedMultiplier positive;  // scale_x / scale_y
  QuantizedMultiplier negative;  // alpha * scale_x / scale_y
};

// GENERATION TIME ONLY: the two multipliers from the scales and the slope.
inline QLeakyRelu q_leaky_relu_params(double scale_x, double scale_y, double alpha) {
  return {quantize_multiplier(scale_x / scale_y), quantize_multiplier(alpha * scale_x / scale_y)};
}

// One element, as above.
template <class TOut>
inline TOut q_leaky_relu_one(int32_t x, const QLeakyRelu& p) {
  return saturate_symmetric<TOut>(
      multiply_small_by_quantized_multiplier(x, x >= 0 ? p.positive : p.negative));
}

template <class TIn, class TOut>
void q_leaky_relu(int64_t n, const TIn* x, const QLeakyRelu& p, TOut* y) {
  for (int64_t i = 0; i < n; ++i) y[i] = q_leaky_relu_one<TOut>(int32_t{x[i]}, p);
}

}  // namespace i2x::kernels
