// Softmax along one axis of a tensor viewed as [outer, axis, inner],
// max-subtracted so large logits do not overflow.
#pragma once

#include <cmath>
#include <cstdint>

namespace i2x::kernels {

template <class T>
void softmax(int64_t outer, int64_t axis, int64_t inner, const T* x, T* y) {
  for (int64_t o = 0; o < outer; ++o) {
    for (int64_t i = 0; i < inner; ++i) {
      const T* in = x + o * axis * inner + i;
      T* out = y + o * axis * inner + i;
      T max = in[0];
      for (int64_t a = 1; a < axis; ++a) max = in[a * inner] > max ? in[a * inner] : max;
      T sum = T{};
      for (int64_t a = 0; a < axis; ++a) {
        out[a * inner] = std::exp(in[a * inner] - max);
        sum += out[a * inner];
      }
      const T scale = T{1} / sum;
      for (int64_t a = 0; a < axis; ++a) out[a * inner] *= scale;
    }
  }
}

}  // namespace i2x::kernels
