// Integer LayerNormalization over the last axis, the scalar reference of the
// fixed-point path. Per row of n int8 / int16 inputs x (scale s):
//   d_i = n * x_i - sum(x)                    (n times x_i - mean, exact)
//   V   = floor(sum(d_i^2) / n) + n^2 * eps_q (n^2 (variance + epsilon), in x units)
//   z_i = d_i / sqrt(V) in Q15.16             (the normalised value, see below)
//   y_i = saturate(multiply_by_quantized_multiplier(z_i, gamma[i]) + beta[i])
// with eps_q = epsilon / s^2 rounded, gamma[i] the multiplier of
// gamma_i / (scale_y * 2^16) and beta[i] = beta_i / scale_y rounded (so the
// affine part costs one multiplier per channel, as a per-channel weight).
// sqrt(V) comes from q_isqrt after V is normalised into [2^60, 2^62) by an
// even shift 2m: R = isqrt(V * 4^m) in [2^30, 2^31), inv = floor(2^61 / R),
// z_i = round_half_up(d_i * inv / 2^(45 - m)) in 64 bits (single rounding).
// No floating point; every intermediate is bounded in a comment.
#pragma once

#include <cmath>
#include <cstdint>

#include "i2x/kernels/q_fixedpoint.h"

namespace i2x::kernels {

// floor(sqrt(v)) for any uint64 v, digit by digit (32 steps, no division).
inline uint32_t q_isqrt(uint64_t v) {
  uint64_t root = 0;
  uint64_t bit = uint64_t{1} << 62;
  while (bit > v) bit >>= 2;
  while (bit != 0) {
    if (v >= root + bit) {
      v -= root + bit;
      root = (root >> 1) + bit;
    } else {
      root >>= 1;
    }
    bit >>= 2;
  }
  return static_cast<uint32_t>(root);
}

// The most elements a row may have: sum(d^2) <= n * (2^16 n)^2 = 2^32 n^3
// stays below 2^64 (and n^2 eps_q below 2^52).
inline constexpr int64_t kQLayerNormMaxInner = 1024;
// eps_q is clamped to [0, kQLayerNormMaxEpsilon] (n^2 eps_q < 2^53).
inline constexpr int64_t kQLayerNormMaxEpsilon = int64_t{1} << 32;

struct QLayerNorm {
  int64_t epsilon = 0;                         // epsilon / scale_x^2, rounded
  const QuantizedMultiplier* gamma = nullptr;  // [inner]: gamma_i / (scale_y * 2^16)
  const int32_t* beta = nullptr;               // [inner] or null: beta_i / scale_y, rounded
};

// GENERATION TIME ONLY: eps_q, one gamma multiplier and one beta.
inline int64_t q_layer_norm_epsilon(double epsilon, double scale_x) {
  const double e = epsilon / (scale_x * scale_x);
  if (!(e > 0.0)) return 0;
  return e >= static_cast<double>(kQLayerNormMaxEpsilon) ? kQLayerNormMaxEpsilon : std::llround(e);
}
inline QuantizedMultiplier q_layer_norm_gamma(double gamma, double scale_y) {
  return quantize_multiplier(gamma / (scale_y * 65536.0));
}
inline int32_t q_layer_norm_beta(double beta, double scale_y) {
  const double b = beta / scale_y;
  constexpr double kMax = 2147483647.0;
  return b >= kMax ? kQMax<int32_t> : (b <= -kMax ? -kQMax<int32_t> : std::lround(b));
}

// The normalised row z (Q15.16, |z_i| <= sqrt(2n) * 2^16 < 2^22) of x[0, n), n in [1, 1024].
template <class T>
void q_layer_norm_z(int64_t n, const T* x, int64_t epsilon, int32_t* z) {
  int64_t sum = 0;  // |sum| <= 2^15 n
  for (int64_t i = 0; i < n; ++i) sum += x[i];
  uint64_t squares = 0;  // <= 2^32 n^3 < 2^62 for n <= 1024
  for (int64_t i = 0; i < n; ++i) {
    const int64_t d = n * x[i] - sum;  // |d| <= 2^16 n
    squares += static_cast<uint64_t>(d * d);
  }
  epsilon = epsilon < 0 ? 0 : (epsilon > kQLayerNormMaxEpsilon ? kQLayerNormMaxEpsilon : epsilon);
  const uint64_t v = squares / static_cast<uint64_t>(n) + static_cast<uint64_t>(n * n * epsilon);
  if (v == 0) {  // every d_i is 0: z is 0 (as float's 0 / sqrt(epsilon))
    for (int64_t i = 0; i < n; ++i) z[i] = 0;
    return;
  }
  int bits = 0;  // bit width of v, <= 53
  while (bits < 64 && (v >> bits) != 0) ++bits;
  const int m = (62 - bits) / 2;                  // v * 4^m in [2^60, 2^62)
  const int64_t root = q_isqrt(v << (2 * m));     // [2^30, 2^31)
  const int64_t inv = (int64_t{1} << 61) / root;  // (2^30, 2^31]
  const int shift = 45 - m;                       // [15, 41]
  for (int64_t i = 0; i < n; ++i) {
    const int64_t d = n * x[i] - sum;
    const int64_t product = d * inv;  // |d| < 2^27, inv <= 2^31: < 2^58
    z[i] = static_cast<int32_t>((product + (int64_t{1} << (shift - 1))) >> shift);
  }
}

// LayerNorm over the last axis of x viewed as [outer, inner] into y, as the
// header says. Returns false (and writes nothing) when inner exceeds
// kQLayerNormMaxInner, which the generator checks at generation time.
template <class TIn, class TOut>
bool q_layer_norm(int64_t outer, int64_t inner, const TIn* x, const QLayerNorm& p, TOut* y) {
  if (inner > kQLayerNormMaxInner) return false;
  if (inner <= 0) return true;  // no element: nothing to write (and no division by 0)
  int32_t z[kQLayerNormMaxInner];
  for (int64_t o = 0; o < outer; ++o) {
    q_layer_norm_z(inner, x + o * inner, p.epsilon, z);
    for (int64_t i = 0; i < inner; ++i) {
      const int64_t scaled = multiply_by_quantized_multiplier(z[i], p.gamma[i]);
      y[o * inner + i] =
          saturate_symmetric<TOut>(scaled + (p.beta != nullptr ? p.beta[i] : int64_t{0}));
    }
  }
  return true;
}

}  // namespace i2x::kernels
