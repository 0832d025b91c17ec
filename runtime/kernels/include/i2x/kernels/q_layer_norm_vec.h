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
// take the reference. Rows go kQLayerNormVecRows at a time (their square
// roots on 64-bit lanes together). q_layer_norm_leaky_relu_vec fuses a
// following Relu / LeakyRelu into the epilogue with the two ops' bits.
#pragma once

#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>

#include "i2x/kernels/q_fixedpoint_lanes.h"
#include "i2x/kernels/q_layer_norm.h"
#include "i2x/kernels/q_leaky_relu.h"

namespace i2x::kernels {

// The longest row the vector path takes (its gamma plans live on the stack).
inline constexpr int64_t kQLayerNormVecMaxInner = 256;
// |z_i| <= sqrt(2n) 2^16 < 2^22 for n <= 1024 (q_layer_norm_z).
inline constexpr int64_t kQLayerNormMaxZ = int64_t{1} << 22;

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

// The lanes' sum (|sum| <= 2^23 here, so no wrap): on AVX-512 a shuffle
// tree (GCC 12 extracts q_vec_sum's lanes one by one there).
inline int64_t q_layer_norm_lane_sum(QI32Vec v) {
#if defined(__AVX512F__)
  return _mm512_reduce_add_epi32(reinterpret_cast<__m512i>(v));
#else
  return q_vec_sum(v);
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
#if defined(__AVX512F__)
    return static_cast<uint64_t>(_mm512_reduce_add_epi64(acc_));  // a shuffle tree
#elif defined(__AVX2__) || defined(__ARM_NEON)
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

// The rows a pass takes together: their integer square roots run on
// 64-bit lanes side by side (kQLayerNormSqrtLanes rows to a vector, the
// chains of kQLayerNormSqrtVectors vectors interleaved) and their divisions are independent (one
// row's scalar chain was most of a 64-element row's time).
inline constexpr int kQLayerNormSqrtLanes = kQLanes / 2;  // one native vector of uint64
inline constexpr int kQLayerNormSqrtVectors = 4;
inline constexpr int kQLayerNormVecRows = kQLayerNormSqrtVectors * kQLayerNormSqrtLanes;

namespace detail {

using QU64Rows = uint64_t __attribute__((vector_size(kQLayerNormSqrtLanes * sizeof(uint64_t))));

// q_isqrt_branchless on every lane (the same selects, lane by lane), in
// place (by reference: a 64-byte vector by value changes the ABI without
// AVX-512). The vectors' steps alternate: independent chains side by side.
inline void q_isqrt_lanes(QU64Rows (&value)[kQLayerNormSqrtVectors]) {
#if defined(__AVX512F__)
  // The same steps with AVX-512 masks: the take of a step is a mask that
  // predicates the subtraction and the bit's addition (5 instructions).
  __m512i v[kQLayerNormSqrtVectors], root[kQLayerNormSqrtVectors];
  for (int h = 0; h < kQLayerNormSqrtVectors; ++h) {
    std::memcpy(&v[h], &value[h], sizeof(v[h]));
    root[h] = _mm512_setzero_si512();
  }
  for (int step = 31; step >= 0; --step) {
    const __m512i bit = _mm512_set1_epi64(static_cast<int64_t>(uint64_t{1} << (2 * step)));
    for (int h = 0; h < kQLayerNormSqrtVectors; ++h) {
      const __m512i trial = _mm512_add_epi64(root[h], bit);
      const __mmask8 take = _mm512_cmpge_epu64_mask(v[h], trial);
      v[h] = _mm512_mask_sub_epi64(v[h], take, v[h], trial);
      const __m512i half = q_mm512_srli_epi64(root[h], 1);
      root[h] = _mm512_mask_add_epi64(half, take, half, bit);
    }
  }
  for (int h = 0; h < kQLayerNormSqrtVectors; ++h)
    std::memcpy(&value[h], &root[h], sizeof(root[h]));
#else
  QU64Rows v[kQLayerNormSqrtVectors], root[kQLayerNormSqrtVectors] = {};
  for (int h = 0; h < kQLayerNormSqrtVectors; ++h) v[h] = value[h];
  for (int step = 31; step >= 0; --step) {
    const uint64_t bit = uint64_t{1} << (2 * step);
    for (int h = 0; h < kQLayerNormSqrtVectors; ++h) {
      const QU64Rows trial = root[h] + bit;
      const QU64Rows take = reinterpret_cast<QU64Rows>(v[h] >= trial);
      v[h] -= trial & take;
      root[h] = (root[h] >> 1) + (take & bit);
    }
  }
  for (int h = 0; h < kQLayerNormSqrtVectors; ++h) value[h] = root[h];
#endif
}

// What a row's normalisation needs: its sum, and z = round_half_up(d inv /
// 2^shift) (inv 0 where v is 0: z is 0; inv 2^31 only in the reference).
struct QLayerNormRow {
  int64_t sum = 0;
  int64_t inv = 0;
  int shift = 15;
};

// The scalar part of q_layer_norm_z for `rows` rows (up to
// kQLayerNormVecRows) of n in [kQLanes, kQLayerNormVecMaxInner] elements.
template <class TIn>
void q_layer_norm_rows(int rows, int64_t n, const TIn* x, int64_t epsilon, QLayerNormRow* out) {
  const int64_t chunks = n / kQLanes;
  const bool pow2 = (n & (n - 1)) == 0;
  const int log2n = 63 - __builtin_clzll(static_cast<uint64_t>(n));
  uint64_t v[kQLayerNormVecRows];
  QU64Rows scaled[kQLayerNormSqrtVectors] = {};
  int m[kQLayerNormVecRows];
  for (int r = 0; r < rows; ++r) {
    const TIn* row = x + r * n;
    QI32Vec lane_sum{};
    QSquareSum squares_of_x;
    for (int64_t c = 0; c < chunks; ++c) {
      const QI32Vec e = q_vec_load(row + c * kQLanes);
      lane_sum += e;  // |sum| <= 2^15 * 256
      squares_of_x.add(e);
    }
    int64_t sum = q_layer_norm_lane_sum(lane_sum);
    uint64_t sum_x2 = squares_of_x.total();
    for (int64_t i = chunks * kQLanes; i < n; ++i) {
      sum += row[i];
      sum_x2 += static_cast<uint64_t>(int64_t{row[i]} * row[i]);
    }
    // sum(d^2) = n^2 sum(x^2) - n sum^2 exactly (both terms <= 2^54 for n <= 256).
    const uint64_t squares = static_cast<uint64_t>(n * n) * sum_x2 -
                             static_cast<uint64_t>(n) * static_cast<uint64_t>(sum * sum);
    v[r] = (pow2 ? squares >> log2n : squares / static_cast<uint64_t>(n)) +
           static_cast<uint64_t>(n * n * epsilon);
    out[r].sum = sum;
    const int bits = v[r] != 0 ? 64 - __builtin_clzll(v[r]) : 0;  // <= 53
    m[r] = (62 - bits) / 2;
    scaled[r / kQLayerNormSqrtLanes][r % kQLayerNormSqrtLanes] =
        v[r] != 0 ? v[r] << (2 * m[r]) : uint64_t{1} << 60;  // [2^60, 2^62)
  }
  for (int r = rows; r < kQLayerNormVecRows; ++r) {  // unused lanes: any valid input
    scaled[r / kQLayerNormSqrtLanes][r % kQLayerNormSqrtLanes] = uint64_t{1} << 60;
  }
  q_isqrt_lanes(scaled);  // the roots, [2^30, 2^31)
  for (int r = 0; r < rows; ++r) {
    const uint64_t root = scaled[r / kQLayerNormSqrtLanes][r % kQLayerNormSqrtLanes];
    out[r].inv = v[r] != 0 ? static_cast<int64_t>((uint64_t{1} << 61) / root) : 0;
    out[r].shift = v[r] != 0 ? 45 - m[r] : 15;
  }
}

// A LayerNorm output (saturated to TMid) through the optional LeakyReLU of
// q_layer_norm_leaky_relu_vec, in TOut's range; lanes and one element.
struct QLayerNormAct {
  bool on = false;
  bool relu = false;  // negative side 0, positive multiplier >= 0: one product
  QLanePlan positive, negative;
  QLaneFusedPlan fused_positive, fused_negative;  // both ok: one product and shift per side
  QLeakyRelu p;
};

template <class TMid>
inline QLayerNormAct q_layer_norm_act(const QLeakyRelu* act) {
  QLayerNormAct a;
  if (act == nullptr) return a;
  a.on = true;
  a.relu = act->negative.multiplier == 0 && act->positive.multiplier >= 0;
  a.positive = q_lane_plan_small(act->positive);
  a.negative = q_lane_plan_small(act->negative);
  a.fused_positive = q_lane_fused_plan(act->positive, true, kQMax<TMid>);
  a.fused_negative = q_lane_fused_plan(act->negative, true, kQMax<TMid>);
  a.p = *act;
  return a;
}

// multiply_small(x, negative) is 0 for a zero multiplier, and the positive
// side of a non-negative multiplier is >= 0 with 0 at x = 0: so ReLU is
// the positive side of max(x, 0).
// With ReLU, max(saturate<TMid>(s), 0) is max(min(s, max(TMid)), 0), and
// that non-negative value times a non-negative multiplier stays
// non-negative (every rounding step of a non-negative product is): only
// TOut's upper saturation is left to do.
template <class TMid, class TOut>
inline QI32Vec q_layer_norm_finish(QI32Vec scaled, const QLayerNormAct& a) {
  const bool fused = a.fused_positive.ok && a.fused_negative.ok;
  if (a.on && a.relu) {
    const QI32Vec positive = q_vec_max(q_vec_min(scaled, q_vec_splat(kQMax<TMid>)), QI32Vec{});
    return q_vec_min(fused ? q_vec_multiply_fused(positive, a.fused_positive)
                           : q_vec_multiply(positive, a.positive),
                     q_vec_splat(kQMax<TOut>));
  }
  const QI32Vec mid = q_vec_saturate<TMid>(scaled);
  if (!a.on) return q_vec_saturate<TOut>(mid);
  const QI32Vec r =
      fused ? (mid >= 0 ? q_vec_multiply_fused(mid, a.fused_positive)
                        : q_vec_multiply_fused(mid, a.fused_negative))
            : (mid >= 0 ? q_vec_multiply(mid, a.positive) : q_vec_multiply(mid, a.negative));
  return q_vec_saturate<TOut>(r);
}

template <class TMid, class TOut>
inline TOut q_layer_norm_finish_one(int64_t scaled, const QLayerNormAct& a) {
  const TMid mid = saturate_symmetric<TMid>(scaled);
  if (!a.on) return static_cast<TOut>(mid);
  return q_leaky_relu_one<TOut>(int32_t{mid}, a.p);
}

// The reference's rows (q_layer_norm into TMid, then q_leaky_relu).
template <class TIn, class TMid, class TOut>
bool q_layer_norm_reference_rows(int64_t outer, int64_t inner, const TIn* x, const QLayerNorm& p,
                                 const QLeakyRelu* act, TOut* y) {
  if constexpr (std::is_same_v<TMid, TOut>) {
    if (act == nullptr) return q_layer_norm(outer, inner, x, p, y);
  }
  if (inner > kQLayerNormMaxInner) return false;
  TMid mid[kQLayerNormMaxInner];
  for (int64_t o = 0; o < outer; ++o) {
    q_layer_norm(1, inner, x + o * inner, p, mid);
    if (act != nullptr) {
      q_leaky_relu(inner, mid, *act, y + o * inner);
    } else {
      for (int64_t i = 0; i < inner; ++i) y[o * inner + i] = static_cast<TOut>(mid[i]);
    }
  }
  return true;
}

template <class TIn, class TMid, class TOut>
bool q_layer_norm_vec_impl(int64_t outer, int64_t inner, const TIn* x, const QLayerNorm& p,
                           const QLeakyRelu* act, TOut* y) {
  constexpr bool kVector =
      (sizeof(TIn) <= 2) && (std::is_same_v<TMid, int8_t> || std::is_same_v<TMid, int16_t>)&&(
                                std::is_same_v<TOut, int8_t> || std::is_same_v<TOut, int16_t>);
  if constexpr (!kVector) {
    return q_layer_norm_reference_rows<TIn, TMid, TOut>(outer, inner, x, p, act, y);
  } else {
    if (inner > kQLayerNormVecMaxInner || inner < kQLanes) {
      return q_layer_norm_reference_rows<TIn, TMid, TOut>(outer, inner, x, p, act, y);
    }
    const int64_t chunks = inner / kQLanes;
    QLaneVecPlan gamma[kQLayerNormVecMaxInner / kQLanes];
    QLaneFusedPlan fused[kQLayerNormVecMaxInner / kQLanes];
    QI32Vec beta[kQLayerNormVecMaxInner / kQLanes];
    // The fast epilogue: every gamma as one 64-bit product and shift (|z| <
    // 2^22), and z gamma + beta within int32 (no saturating add).
    bool fast = true;
    for (int64_t c = 0; c < chunks; ++c) {
      gamma[c] = q_lane_vec_plan(p.gamma + c * kQLanes, 1);
      fused[c] = q_lane_fused_plan(p.gamma + c * kQLanes, 1, false, kQLayerNormMaxZ);
      beta[c] = p.beta != nullptr ? q_vec_load(p.beta + c * kQLanes) : QI32Vec{};
      fast = fast && fused[c].ok;
    }
    for (int64_t i = 0; fast && i < chunks * kQLanes; ++i) {
      const int64_t b = p.beta != nullptr ? p.beta[i] : 0;
      fast = q_lane_bound(q_lane_plan(p.gamma[i]), kQLayerNormMaxZ) + (b < 0 ? -b : b) <
             std::numeric_limits<int32_t>::max();
    }
    const QLayerNormAct a = q_layer_norm_act<TMid>(act);
    const int64_t epsilon =
        p.epsilon < 0 ? 0 : (p.epsilon > kQLayerNormMaxEpsilon ? kQLayerNormMaxEpsilon : p.epsilon);
    const int64_t n = inner;
    for (int64_t o0 = 0; o0 < outer; o0 += kQLayerNormVecRows) {
      const int rows =
          static_cast<int>(outer - o0 < kQLayerNormVecRows ? outer - o0 : kQLayerNormVecRows);
      QLayerNormRow stats[kQLayerNormVecRows];
      q_layer_norm_rows(rows, n, x + o0 * n, epsilon, stats);
      for (int r = 0; r < rows; ++r) {
        const TIn* row = x + (o0 + r) * n;
        TOut* out = y + (o0 + r) * n;
        const int64_t sum = stats[r].sum, inv = stats[r].inv;
        const int shift = stats[r].shift;
        if (inv >= (int64_t{1} << 31)) {  // no int32 operand: this row as the reference
          q_layer_norm_reference_rows<TIn, TMid, TOut>(1, inner, row, p, act, out);
          continue;
        }
        const QI32Vec vn = q_vec_splat(static_cast<int32_t>(n));
        const QI32Vec vsum = q_vec_splat(static_cast<int32_t>(sum));
        for (int64_t c = 0; c < chunks; ++c) {
          const QI32Vec d = vn * q_vec_load(row + c * kQLanes) - vsum;  // |d| <= 2^24
          const QI32Vec z = inv != 0 ? q_layer_norm_scale(d, inv, shift) : QI32Vec{};
          const QI32Vec scaled =
              fast ? q_vec_multiply_fused(z, fused[c]) + beta[c]
                   : q_vec_add_saturated(q_vec_multiply_lanes(z, gamma[c]), beta[c]);
          q_vec_store(out + c * kQLanes, q_layer_norm_finish<TMid, TOut>(scaled, a));
        }
        for (int64_t i = chunks * kQLanes; i < n; ++i) {
          const int64_t d = n * row[i] - sum;
          const int32_t z =
              inv != 0 ? static_cast<int32_t>((d * inv + (int64_t{1} << (shift - 1))) >> shift) : 0;
          const int64_t scaled = multiply_by_quantized_multiplier(z, p.gamma[i]);
          out[i] = q_layer_norm_finish_one<TMid, TOut>(
              scaled + (p.beta != nullptr ? p.beta[i] : int64_t{0}), a);
        }
      }
    }
    return true;
  }
}

}  // namespace detail

template <class TIn, class TOut>
bool q_layer_norm_vec(int64_t outer, int64_t inner, const TIn* x, const QLayerNorm& p, TOut* y) {
  return detail::q_layer_norm_vec_impl<TIn, TOut, TOut>(outer, inner, x, p, nullptr, y);
}

// LayerNorm -> (Leaky)ReLU fused, exactly q_layer_norm<TIn, TMid> followed
// by q_leaky_relu<TMid, TOut> (TMid the LayerNorm output's storage): the
// LayerNorm's saturation to TMid, then the activation's multiplier per side,
// without the TMid tensor in memory.
template <class TIn, class TMid, class TOut>
bool q_layer_norm_leaky_relu_vec(int64_t outer, int64_t inner, const TIn* x, const QLayerNorm& p,
                                 const QLeakyRelu& act, TOut* y) {
  return detail::q_layer_norm_vec_impl<TIn, TMid, TOut>(outer, inner, x, p, &act, y);
}

}  // namespace i2x::kernels
