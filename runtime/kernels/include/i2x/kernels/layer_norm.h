// LayerNormalization over the trailing `inner` elements of each of `outer`
// rows: y = (x - mean) / sqrt(var + epsilon) * scale + bias. Scale and bias
// hold `inner` values (bias may be null); mean and inv_std_dev, when not
// null, receive one value per row.
#pragma once

#include <cmath>
#include <cstdint>

namespace i2x::kernels {

namespace detail {

// sum over i < n of f(i): with n a multiple of 16, in 16 partial sums and a
// fixed pairwise tree, which the compiler vectorises without reassociating.
template <class T, class F>
T lane_sum(int64_t n, F f) {
  constexpr int kLanes = 16;
  if (n % kLanes != 0) {
    T sum = T{};
    for (int64_t i = 0; i < n; ++i) sum += f(i);
    return sum;
  }
  T part[kLanes] = {};
  for (int64_t i = 0; i < n; i += kLanes) {
    for (int j = 0; j < kLanes; ++j) part[j] += f(i + j);
  }
  for (int width = kLanes / 2; width >= 1; width /= 2) {
    for (int j = 0; j < width; ++j) part[j] += part[j + width];
  }
  return part[0];
}

}  // namespace detail

template <class T>
void layer_norm(int64_t outer, int64_t inner, T epsilon, const T* x, const T* scale, const T* bias,
                T* y, T* mean = nullptr, T* inv_std_dev = nullptr) {
  for (int64_t o = 0; o < outer; ++o) {
    const T* in = x + o * inner;
    T* out = y + o * inner;
    const T sum = detail::lane_sum<T>(inner, [in](int64_t i) { return in[i]; });
    const T mu = sum / static_cast<T>(inner);
    const T squares =
        detail::lane_sum<T>(inner, [in, mu](int64_t i) { return (in[i] - mu) * (in[i] - mu); });
    const T inv = T{1} / std::sqrt(squares / static_cast<T>(inner) + epsilon);
    for (int64_t i = 0; i < inner; ++i) {
      out[i] = (in[i] - mu) * inv * scale[i] + (bias != nullptr ? bias[i] : T{});
    }
    if (mean != nullptr) mean[o] = mu;
    if (inv_std_dev != nullptr) inv_std_dev[o] = inv;
  }
}

}  // namespace i2x::kernels
