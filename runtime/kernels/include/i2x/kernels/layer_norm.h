// LayerNormalization over the trailing `inner` elements of each of `outer`
// rows: y = (x - mean) / sqrt(var + epsilon) * scale + bias. Scale and bias
// hold `inner` values (bias may be null); mean and inv_std_dev, when not
// null, receive one value per row.
#pragma once

#include <cmath>
#include <cstdint>

namespace i2x::kernels {

template <class T>
void layer_norm(int64_t outer, int64_t inner, T epsilon, const T* x, const T* scale, const T* bias,
                T* y, T* mean = nullptr, T* inv_std_dev = nullptr) {
  for (int64_t o = 0; o < outer; ++o) {
    const T* in = x + o * inner;
    T* out = y + o * inner;
    T sum = T{};
    for (int64_t i = 0; i < inner; ++i) sum += in[i];
    const T mu = sum / static_cast<T>(inner);
    T squares = T{};
    for (int64_t i = 0; i < inner; ++i) squares += (in[i] - mu) * (in[i] - mu);
    const T inv = T{1} / std::sqrt(squares / static_cast<T>(inner) + epsilon);
    for (int64_t i = 0; i < inner; ++i) {
      out[i] = (in[i] - mu) * inv * scale[i] + (bias != nullptr ? bias[i] : T{});
    }
    if (mean != nullptr) mean[o] = mu;
    if (inv_std_dev != nullptr) inv_std_dev[o] = inv;
  }
}

}  // namespace i2x::kernels
