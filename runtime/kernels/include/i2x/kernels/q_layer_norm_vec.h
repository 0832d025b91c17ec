// q_layer_norm's SIMD variant (ISA tag `vec`, q_fixedpoint_lanes.h): the
// same arguments and exactly the reference's bits (q_layer_norm_vec_test.cc).
// Per row: sum(x) and sum(x^2) on int32 / uint64 lanes, then sum(d^2) by the
// exact identity sum((n x_i - S)^2) = n^2 sum(x^2) - n S^2; the row's
// scalar steps (variance, integer square root, reciprocal) as the
// reference; z_i = round_half_up(d_i inv / 2^shift) on 64-bit lane
// products (an arithmetic 64-bit shift: AVX-512's own, AVX2's by the sign
// trick (x >>> s ^ 2^(63-s)) - 2^(63-s), NEON's VSHL by -s); the per-channel
// gamma multipliers per lane. Rows longer than kQLayerNormVecMaxInner, a
// reciprocal of exactly 2^31 (no int32 operand) and non-int8 / int16 types
// take the reference.
#pragma once

#include <cstdint>
#include <cstring>
#include <type_traits>

#include "i2x/kernels/q_fixedpoint_lanes.h"
#include "i2x/kernels/q_layer_norm.h"

namespace i2x::kernels {

// The longest row the vector path takes (its gamma plans live on the stack).
inline constexpr int64_t kQLayerNormVecMaxInner = 256;

namespace detail {

// q_isqrt(v) without data-dependent branches (the same digit-by-digit steps
// as selects; 31 of them for v < 2^62, which is all q_layer_norm_z takes):
// floor(sqrt(v)).
inline uint32_t q_isqrt_branchless(uint64_t v) {
  uint64_t root = 0;
  for (int step = 31; step >= 0; --step) {
    const uint64_t bit = uint64_t{1} << (2 * step);
    const uint64_t trial = root + bit;
    const uint64_t take = v >= trial ? ~uint64_t{0} : 0;
    v -= trial & take;
    root = (root >> 1) + (bit & take);
  }
  return static_cast<uint32_t>(root);
}

// round_half_up(d[i] * inv / 2^shift) lane-wise, as q_layer_norm_z: inv in
// (2^30, 2^31), |d| < 2^25, shift in [15, 41]; the result fits int32.
inline QI32Vec q_layer_norm_scale(QI32Vec d, int64_t inv, int shift) {
  const int64_t half = int64_t{1} << (shift - 1);
#if defined(__AVX512F__) || defined(__AVX2__)
#if defined(__AVX512F__)
  const __m512i vd = reinterpret_cast<__m512i>(d);
  const __m512i vi = _mm512_set1_epi64(inv), vh = _mm512_set1_epi64(half);
  const __m128i count = _mm_cvtsi32_si128(shift);
  const __m512i even = q_mm512_sra_epi64(_mm512_add_epi64(q_mm512_mul_epi32(vd, vi), vh), count);
  const __m512i odd = q_mm512_sra_epi64(
      _mm512_add_epi64(q_mm512_mul_epi32(q_mm512_srli_epi64(vd, 32), vi), vh), count);
  return reinterpret_cast<QI32Vec>(
      _mm512_mask_blend_epi32(0xAAAA, even, q_mm512_slli_epi64(odd, 32)));
#else
  const __m256i vd = reinterpret_cast<__m256i>(d);
  const __m256i vi = _mm256_set1_epi64x(inv), vh = _mm256_set1_epi64x(half);
  const __m128i count = _mm_cvtsi32_si128(shift);
  const __m256i sign = _mm256_set1_epi64x(int64_t{1} << (63 - shift));
  auto sra = [&](__m256i v) {  // arithmetic: flip the shifted-in sign bit's meaning
    return _mm256_sub_epi64(_mm256_xor_si256(_mm256_srl_epi64(v, count), sign), sign);
  };
  const __m256i even = sra(_mm256_add_epi64(_mm256_mul_epi32(vd, vi), vh));
  const __m256i odd = sra(_mm256_add_epi64(_mm256_mul_epi32(_mm256_srli_epi64(vd, 32), vi), vh));
  return reinterpret_cast<QI32Vec>(_mm256_blend_epi32(even, _mm256_slli_epi64(odd, 32), 0xAA));
#endif
#elif defined(__ARM_NEON)
  const int32x4_t vd = reinterpret_cast<int32x4_t>(d);
  const int32x2_t vi = vdup_n_s32(static_cast<int32_t>(inv));
  const int64x2_t vh = vdupq_n_s64(half), count = vdupq_n_s64(-shift);
  const int64x2_t low = vshlq_s64(vaddq_s64(vmull_s32(vget_low_s32(vd), vi), vh), count);
  const int64x2_t high = vshlq_s64(vaddq_s64(vmull_s32(vget_high_s32(vd), vi), vh), count);
  return reinterpret_cast<QI32Vec>(vcombine_s32(vmovn_s64(low), vmovn_s64(high)));
#else
  QI32Vec z;
  for (int i = 0; i < kQLanes; ++i) {
    z[i] = static_cast<int32_t>((int64_t{d[i]} * inv + half) >> shift);
  }
  return z;
#endif
}

// The sum of the squares of int32 lanes with |v| <= 2^15, exact in 64 bits:
// VPMULDQ on the even and odd lanes (x86), VMLAL.S32 (NEON), else lane by lane.
class QSquareSum {
 public:
  void add(QI32Vec v) {
#if defined(__AVX512F__)
    const __m512i x = reinterpret_cast<__m512i>(v);
    const __m512i odd = q_mm512_srli_epi64(x, 32);
    acc_ = _mm512_add_epi64(acc_,
                            _mm512_add_epi64(q_mm512_mul_epi32(x, x), q_mm512_mul_epi32(odd, odd)));
#elif defined(__AVX2__)
    const __m256i x = reinterpret_cast<__m256i>(v);
    const __m256i odd = _mm256_srli_epi64(x, 32);
    acc_ = _mm256_add_epi64(acc_,
                            _mm256_add_epi64(_mm256_mul_epi32(x, x), _mm256_mul_epi32(odd, odd)));
#elif defined(__ARM_NEON)
    const int32x4_t x = reinterpret_cast<int32x4_t>(v);
    acc_ = vmlal_s32(acc_, vget_low_s32(x), vget_low_s32(x));
    acc_ = vmlal_s32(acc_, vget_high_s32(x), vget_high_s32(x));
#else
    for (int i = 0; i < kQLanes; ++i) acc_ += static_cast<uint64_t>(int64_t{v[i]} * v[i]);
#endif
  }
  uint64_t total() const {
#if defined(__AVX512F__) || defined(__AVX2__) || defined(__ARM_NEON)
    uint64_t lanes[sizeof(acc_) / sizeof(uint64_t)];
    std::memcpy(lanes, &acc_, sizeof(acc_));
    uint64_t t = 0;
    for (const uint64_t l : lanes) t += l;
    return t;
#else
    return acc_;
#endif
  }

 private:
#if defined(__AVX512F__)
  __m512i acc_ = _mm512_setzero_si512();
#elif defined(__AVX2__)
  __m256i acc_ = _mm256_setzero_si256();
#elif defined(__ARM_NEON)
  int64x2_t acc_ = vdupq_n_s64(0);
#else
  uint64_t acc_ = 0;
#endif
};

}  // namespace detail

template <class TIn, class TOut>
bool q_layer_norm_vec(int64_t outer, int64_t inner, const TIn* x, const QLayerNorm& p, TOut* y) {
  constexpr bool kVector =
      (sizeof(TIn) <= 2) && (std::is_same_v<TOut, int8_t> || std::is_same_v<TOut, int16_t>);
  if constexpr (!kVector) {
    return q_layer_norm(outer, inner, x, p, y);
  } else {
    if (inner > kQLayerNormVecMaxInner || inner < kQLanes) {
      return q_layer_norm(outer, inner, x, p, y);
    }
    const int64_t chunks = inner / kQLanes;
    QLaneVecPlan gamma[kQLayerNormVecMaxInner / kQLanes];
    QI32Vec beta[kQLayerNormVecMaxInner / kQLanes];
    for (int64_t c = 0; c < chunks; ++c) {
      gamma[c] = q_lane_vec_plan(p.gamma + c * kQLanes, 1);
      beta[c] = p.beta != nullptr ? q_vec_load(p.beta + c * kQLanes) : QI32Vec{};
    }
    const int64_t epsilon =
        p.epsilon < 0 ? 0 : (p.epsilon > kQLayerNormMaxEpsilon ? kQLayerNormMaxEpsilon : p.epsilon);
    const int64_t n = inner;
    for (int64_t o = 0; o < outer; ++o) {
      const TIn* row = x + o * inner;
      TOut* out = y + o * inner;
      QI32Vec lane_sum{};
      detail::QSquareSum squares_of_x;
      for (int64_t c = 0; c < chunks; ++c) {
        const QI32Vec v = q_vec_load(row + c * kQLanes);
        lane_sum += v;  // |sum| <= 2^15 * 256
        squares_of_x.add(v);
      }
      int64_t sum = q_vec_sum(lane_sum);
      uint64_t sum_x2 = squares_of_x.total();
      for (int64_t i = chunks * kQLanes; i < n; ++i) {
        sum += row[i];
        sum_x2 += static_cast<uint64_t>(int64_t{row[i]} * row[i]);
      }
      // sum(d^2) = n^2 sum(x^2) - n sum^2 exactly (both terms <= 2^54 for n <= 256).
      const uint64_t squares = static_cast<uint64_t>(n * n) * sum_x2 -
                               static_cast<uint64_t>(n) * static_cast<uint64_t>(sum * sum);
      const uint64_t v =
          squares / static_cast<uint64_t>(n) + static_cast<uint64_t>(n * n * epsilon);
      int64_t inv = 0;
      int shift = 15;
      if (v != 0) {
        const int bits = 64 - __builtin_clzll(v);  // bit width of v, <= 53
        const int m = (62 - bits) / 2;
        const int64_t root = detail::q_isqrt_branchless(v << (2 * m));
        inv = (int64_t{1} << 61) / root;
        shift = 45 - m;
      }
      if (inv >= (int64_t{1} << 31)) {  // no int32 operand: this row as the reference
        q_layer_norm(1, inner, row, p, out);
        continue;
      }
      const QI32Vec vn = q_vec_splat(static_cast<int32_t>(n));
      const QI32Vec vsum = q_vec_splat(static_cast<int32_t>(sum));
      for (int64_t c = 0; c < chunks; ++c) {
        const QI32Vec d = vn * q_vec_load(row + c * kQLanes) - vsum;  // |d| <= 2^24
        const QI32Vec z = v != 0 ? detail::q_layer_norm_scale(d, inv, shift) : QI32Vec{};
        const QI32Vec scaled = q_vec_add_saturated(q_vec_multiply_lanes(z, gamma[c]), beta[c]);
        q_vec_store(out + c * kQLanes, q_vec_saturate<TOut>(scaled));
      }
      for (int64_t i = chunks * kQLanes; i < n; ++i) {
        const int64_t d = n * row[i] - sum;
        const int32_t z =
            v != 0 ? static_cast<int32_t>((d * inv + (int64_t{1} << (shift - 1))) >> shift) : 0;
        const int64_t scaled = multiply_by_quantized_multiplier(z, p.gamma[i]);
        out[i] = saturate_symmetric<TOut>(scaled + (p.beta != nullptr ? p.beta[i] : int64_t{0}));
      }
    }
    return true;
  }
}

}  // namespace i2x::kernels
