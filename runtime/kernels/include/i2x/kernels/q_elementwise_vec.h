// SIMD variants (ISA tag `vec`, q_fixedpoint_lanes.h) of the elementwise
// integer kernels: q_add_vec, q_mul_vec (q_elementwise.h), q_leaky_relu_vec
// (q_leaky_relu.h), q_rescale_vec and q_quantize_vec (q_requantize.h) and
// q_concat_part_vec (q_elementwise.h). The same arguments
// and exactly the reference's bits (q_elementwise_vec_test.cc): each
// multiplier is fixed per call, so it is planned once and applied kQLanes
// lanes at a time; rows whose inner strides are 0 or 1 take the vector loop
// (a row's tail gathered into one more vector), any other walk (short rows,
// other strides) is gathered kQLanes elements at a time across rows.
#pragma once

#include <cstdint>
#include <limits>
#include <type_traits>

#include "i2x/kernels/q_elementwise.h"
#include "i2x/kernels/q_fixedpoint_lanes.h"
#include "i2x/kernels/q_leaky_relu.h"
#include "i2x/kernels/q_requantize.h"

namespace i2x::kernels {

namespace detail {

template <class T>
inline constexpr bool kQVecStorable =
    std::is_same_v<T, int8_t> || std::is_same_v<T, int16_t> || std::is_same_v<T, int32_t>;

// vf on kQLanes (a, b) pairs gathered into int32 lanes; the first `count`
// results stored to y (the other lanes hold earlier or zero operands of
// the same types: computed, never stored).
template <class R, class VecFn>
inline void q_store_gathered(const int32_t* ga, const int32_t* gb, int count, R* y,
                             const VecFn& vf) {
  const QI32Vec r = vf(q_vec_load(ga), q_vec_load(gb));
  if (count == kQLanes) {
    q_vec_store(y, r);
    return;
  }
  for (int l = 0; l < count; ++l) y[l] = static_cast<R>(r[l]);
}

// One row of n outputs y[i] = f(a[i * SA], b[i * SB]) with SA, SB in {0, 1}:
// vf on kQLanes lanes at a time, the tail's elements gathered into one more.
template <int SA, int SB, class A, class B, class R, class VecFn>
void q_row2_vec(int64_t n, const A* a, const B* b, R* y, const VecFn& vf) {
  int64_t i = 0;
  const QI32Vec ca = q_vec_splat(int32_t{a[0]}), cb = q_vec_splat(int32_t{b[0]});
  for (; i + kQLanes <= n; i += kQLanes) {
    const QI32Vec va = SA == 1 ? q_vec_load(a + i) : ca;
    const QI32Vec vb = SB == 1 ? q_vec_load(b + i) : cb;
    q_vec_store(y + i, vf(va, vb));
  }
  if (i == n) return;
  alignas(64) int32_t ga[kQLanes] = {}, gb[kQLanes] = {};
  for (int l = 0; i + l < n; ++l) {
    ga[l] = a[(i + l) * SA];
    gb[l] = b[(i + l) * SB];
  }
  q_store_gathered(ga, gb, static_cast<int>(n - i), y + i, vf);
}

// broadcast2's walk (contiguous y) with the vector rows above; rows shorter
// than the lanes or with other inner strides (the decoder's [.., 50, 2]
// products) gathered kQLanes elements at a time across rows, in y's order.
template <class A, class B, class R, class VecFn>
void q_broadcast2_vec(const BroadcastShape& s, const A* a, const B* b, R* y, const VecFn& vf) {
  const int64_t n = inner_dim(s);
  const int64_t sa = inner_stride(s, 0);
  const int64_t sb = inner_stride(s, 1);
  R* out = y;
  if (n < kQLanes || sa < 0 || sa > 1 || sb < 0 || sb > 1) {
    alignas(64) int32_t ga[kQLanes] = {}, gb[kQLanes] = {};
    int count = 0;
    for_each_row<2>(s, [&](const int64_t* off) {
      for (int64_t i = 0; i < n; ++i) {
        ga[count] = a[off[0] + i * sa];
        gb[count] = b[off[1] + i * sb];
        if (++count == kQLanes) {
          q_store_gathered(ga, gb, kQLanes, out, vf);
          out += kQLanes;
          count = 0;
        }
      }
    });
    if (count > 0) q_store_gathered(ga, gb, count, out, vf);
    return;
  }
  for_each_row<2>(s, [&](const int64_t* off) {
    const A* pa = a + off[0];
    const B* pb = b + off[1];
    if (sa == 1 && sb == 1) {
      q_row2_vec<1, 1>(n, pa, pb, out, vf);
    } else if (sa == 1 && sb == 0) {
      q_row2_vec<1, 0>(n, pa, pb, out, vf);
    } else if (sa == 0 && sb == 1) {
      q_row2_vec<0, 1>(n, pa, pb, out, vf);
    } else {
      q_row2_vec<0, 0>(n, pa, pb, out, vf);
    }
    out += n;
  });
}

// q_add_one's steps as fused multiplies (q_lane_fused_plan) where the
// operand ranges prove them exact: a 2^L never saturates (so
// M_a(saturating_left_shift(a, L)) is the plan with left L + left(M_a)),
// |M_a(.)| + |M_b(.)| stays within int32 (the saturating add is a plain
// one), and M_out's plan holds for that sum. `terms` false: the plain steps.
struct QAddFused {
  bool terms = false;
  QLaneFusedPlan a, b, out;
};

inline QLanePlan q_add_term_plan(int32_t pre, QuantizedMultiplier m) {
  return q_lane_plan_shifts(pre + (m.shift > 0 ? m.shift : 0), m.multiplier,
                            m.shift > 0 ? 0 : -m.shift);
}

template <class TA, class TB>
QAddFused q_add_fused_plans(const QAdd& p) {
  QAddFused f;
  if (p.left_shift < 0 || p.left_shift > 30) return f;
  const int64_t a_max = int64_t{std::numeric_limits<TA>::max()} + 1;
  const int64_t b_max = int64_t{std::numeric_limits<TB>::max()} + 1;
  const QLanePlan pa = q_add_term_plan(p.left_shift, p.a), pb = q_add_term_plan(p.left_shift, p.b);
  const int64_t sum_max = q_lane_bound(pa, a_max) + q_lane_bound(pb, b_max);
  if (sum_max > std::numeric_limits<int32_t>::max()) return f;
  f.a = q_lane_fused_plan(pa, a_max);
  f.b = q_lane_fused_plan(pb, b_max);
  f.out = q_lane_fused_plan(p.out, false, sum_max);
  f.terms = f.a.ok && f.b.ok;
  return f;
}

}  // namespace detail

// q_add, kQLanes lanes at a time.
template <class TA, class TB, class TY>
void q_add_vec(const BroadcastShape& s, const TA* a, const TB* b, const QAdd& p, TY* y) {
  if constexpr (!detail::kQVecStorable<TY>) {
    q_add(s, a, b, p, y);
  } else {
    const QLanePlan shift = q_lane_plan_shifts(p.left_shift, 0, 0);
    const QLanePlan pa = q_lane_plan(p.a), pb = q_lane_plan(p.b), po = q_lane_plan(p.out);
    // The fast form (detail::q_add_fused_plans): each operand's left shift
    // and multiplier one 64-bit product and shift, the sum without saturation.
    const detail::QAddFused fast = detail::q_add_fused_plans<TA, TB>(p);
    if (fast.terms && fast.out.ok && (fast.a.exact_shift >= 0 || fast.b.exact_shift >= 0)) {
      // One operand at the common scale's power of two (q_add_params makes the
      // larger-scale one 2^30): its term is one shift.
      auto run = [&](auto a_exact) {
        const int32_t e = a_exact ? fast.a.exact_shift : fast.b.exact_shift;
        const QLaneFusedPlan& other = a_exact ? fast.b : fast.a;
        auto vf = [&](QI32Vec x, QI32Vec z) {
          const QI32Vec sum = a_exact ? (x << e) + q_vec_multiply_fused(z, other)
                                      : q_vec_multiply_fused(x, other) + (z << e);
          return q_vec_saturate<TY>(q_vec_multiply_fused(sum, fast.out));
        };
        detail::q_broadcast2_vec(s, a, b, y, vf);
      };
      if (fast.a.exact_shift >= 0) return run(std::true_type{});
      return run(std::false_type{});
    }
    auto vf = [&](QI32Vec x, QI32Vec z) {
      if (fast.terms) {
        const QI32Vec sum = q_vec_multiply_fused(x, fast.a) + q_vec_multiply_fused(z, fast.b);
        return q_vec_saturate<TY>(fast.out.ok ? q_vec_multiply_fused(sum, fast.out)
                                              : q_vec_multiply(sum, po));
      }
      const QI32Vec sa = q_vec_multiply(q_vec_left_shift(x, shift), pa);
      const QI32Vec sb = q_vec_multiply(q_vec_left_shift(z, shift), pb);
      return q_vec_saturate<TY>(q_vec_multiply(q_vec_add_saturated(sa, sb), po));
    };
    detail::q_broadcast2_vec(s, a, b, y, vf);
  }
}

// q_mul, kQLanes lanes at a time (the int8 / int16 / uint8 product is exact in int32).
template <class TA, class TB, class TY>
void q_mul_vec(const BroadcastShape& s, const TA* a, const TB* b, const QMul& p, TY* y) {
  if constexpr (!detail::kQVecStorable<TY> || sizeof(TA) > 2 || sizeof(TB) > 2) {
    q_mul(s, a, b, p, y);
  } else {
    const QLanePlan po = q_lane_plan(p.out);
    // |a b| <= (max(TA) + 1) (max(TB) + 1): one 64-bit product and shift where that proves it.
    const QLaneFusedPlan fast =
        q_lane_fused_plan(p.out, false,
                          (int64_t{std::numeric_limits<TA>::max()} + 1) *
                              (int64_t{std::numeric_limits<TB>::max()} + 1));
    if (fast.ok && fast.exact_shift >= 0) {  // a multiplier of 2^30 (a mask product): one shift
      const int32_t e = fast.exact_shift;
      auto vf = [e](QI32Vec x, QI32Vec z) { return q_vec_saturate<TY>((x * z) << e); };
      return detail::q_broadcast2_vec(s, a, b, y, vf);
    }
    auto vf = [&](QI32Vec x, QI32Vec z) {
      return q_vec_saturate<TY>(fast.ok ? q_vec_multiply_fused(x * z, fast)
                                        : q_vec_multiply(x * z, po));
    };
    detail::q_broadcast2_vec(s, a, b, y, vf);
  }
}

// q_leaky_relu, kQLanes lanes at a time (both sides computed, one selected).
template <class TIn, class TOut>
void q_leaky_relu_vec(int64_t n, const TIn* x, const QLeakyRelu& p, TOut* y) {
  if constexpr (!detail::kQVecStorable<TOut> || sizeof(TIn) > 2) {
    q_leaky_relu(n, x, p, y);
  } else {
    const QLanePlan pos = q_lane_plan_small(p.positive), neg = q_lane_plan_small(p.negative);
    // The bulk's end computed once: with `i + kQLanes <= n` GCC 12 warned (-Werror) that the
    // int16 -> int16 tail loop overflows i, at a size whose tail is empty.
    const int64_t bulk = n - n % kQLanes;
    for (int64_t i = 0; i < bulk; i += kQLanes) {
      const QI32Vec v = q_vec_load(x + i);
      const QI32Vec r = v >= 0 ? q_vec_multiply(v, pos) : q_vec_multiply(v, neg);
      q_vec_store(y + i, q_vec_saturate<TOut>(r));
    }
    for (int64_t i = bulk; i < n; ++i) y[i] = q_leaky_relu_one<TOut>(int32_t{x[i]}, p);
  }
}

// q_rescale, kQLanes lanes at a time.
template <class TIn, class TOut>
void q_rescale_vec(int64_t n, const TIn* x, QuantizedMultiplier m, TOut* y) {
  if constexpr (!detail::kQVecStorable<TOut> || sizeof(TIn) > 2) {
    q_rescale(n, x, m, y);
  } else {
    const QLanePlan plan = q_lane_plan_small(m);
    int64_t i = 0;
    for (; i + kQLanes <= n; i += kQLanes) {
      q_vec_store(y + i, q_vec_saturate<TOut>(q_vec_multiply(q_vec_load(x + i), plan)));
    }
    for (; i < n; ++i) {
      y[i] = saturate_symmetric<TOut>(multiply_small_by_quantized_multiplier(int32_t{x[i]}, m));
    }
  }
}

namespace detail {

#if defined(__AVX512F__) || defined(__AVX2__) || defined(__aarch64__)
inline constexpr bool kQQuantizeLanes = true;
#else
inline constexpr bool kQQuantizeLanes = false;  // armv7 NEON is not IEEE: the reference
#endif

// q_quantize of kQLanes floats: the same IEEE product; in-range lanes
// rounded in the current mode as nearbyint (VCVTPS2DQ, AArch64 FRINTI), the
// others saturated (NaN 0) and counted in *saturated.
template <class T>
inline QI32Vec q_quantize_lanes(const float* x, float inv_scale, int64_t* saturated) {
  constexpr float kLimit = static_cast<float>(kQMax<T>) + 0.5f;
  constexpr int32_t kMax = kQMax<T>;
#if defined(__AVX512F__)
  const __m512 v = _mm512_mul_ps(_mm512_loadu_ps(x), _mm512_set1_ps(inv_scale));
  const __mmask16 in = _mm512_cmp_ps_mask(v, _mm512_set1_ps(-kLimit), _CMP_GT_OQ) &
                       _mm512_cmp_ps_mask(v, _mm512_set1_ps(kLimit), _CMP_LT_OQ);
  const __mmask16 positive = _mm512_cmp_ps_mask(v, _mm512_setzero_ps(), _CMP_GT_OQ);
  const __mmask16 nan = _mm512_cmp_ps_mask(v, v, _CMP_UNORD_Q);
  __m512i r = _mm512_maskz_cvtps_epi32(in, v);  // NaN and other lanes: 0
  r = _mm512_mask_mov_epi32(r, static_cast<__mmask16>(~in & positive), _mm512_set1_epi32(kMax));
  r = _mm512_mask_mov_epi32(r, static_cast<__mmask16>(~in & ~positive & ~nan),
                            _mm512_set1_epi32(-kMax));
  *saturated += __builtin_popcount(static_cast<unsigned>(~in) & 0xFFFFu);
  return reinterpret_cast<QI32Vec>(r);
#elif defined(__AVX2__)
  const __m256 v = _mm256_mul_ps(_mm256_loadu_ps(x), _mm256_set1_ps(inv_scale));
  const __m256 in = _mm256_and_ps(_mm256_cmp_ps(v, _mm256_set1_ps(-kLimit), _CMP_GT_OQ),
                                  _mm256_cmp_ps(v, _mm256_set1_ps(kLimit), _CMP_LT_OQ));
  const __m256i positive = _mm256_castps_si256(_mm256_cmp_ps(v, _mm256_setzero_ps(), _CMP_GT_OQ));
  const __m256i nan = _mm256_castps_si256(_mm256_cmp_ps(v, v, _CMP_UNORD_Q));
  const __m256i sat = _mm256_andnot_si256(
      nan, _mm256_blendv_epi8(_mm256_set1_epi32(-kMax), _mm256_set1_epi32(kMax), positive));
  const __m256i r = _mm256_blendv_epi8(sat, _mm256_cvtps_epi32(v), _mm256_castps_si256(in));
  *saturated += __builtin_popcount(~static_cast<unsigned>(_mm256_movemask_ps(in)) & 0xFFu);
  return reinterpret_cast<QI32Vec>(r);
#elif defined(__aarch64__)
  static_assert(kQLanes == 4);
  const float32x4_t v = vmulq_f32(vld1q_f32(x), vdupq_n_f32(inv_scale));
  const uint32x4_t in =
      vandq_u32(vcgtq_f32(v, vdupq_n_f32(-kLimit)), vcltq_f32(v, vdupq_n_f32(kLimit)));
  const uint32x4_t positive = vcgtq_f32(v, vdupq_n_f32(0.0f));
  const uint32x4_t number = vceqq_f32(v, v);
  const int32x4_t sat = vandq_s32(vreinterpretq_s32_u32(number),
                                  vbslq_s32(positive, vdupq_n_s32(kMax), vdupq_n_s32(-kMax)));
  const int32x4_t r = vbslq_s32(in, vcvtq_s32_f32(vrndiq_f32(v)), sat);
  *saturated += 4 - static_cast<int64_t>(vaddvq_u32(vshrq_n_u32(in, 31)));
  return reinterpret_cast<QI32Vec>(r);
#else
  static_cast<void>(x);
  static_cast<void>(inv_scale);
  static_cast<void>(saturated);
  return QI32Vec{};  // unreachable: kQQuantizeLanes is false
#endif
}

}  // namespace detail

// q_quantize (the model's float input boundary), kQLanes floats at a time
// where the ISA has an IEEE vector multiply and rounding (x86, AArch64), the
// reference elsewhere and on the tail: the same bits and the same count.
template <class T>
int64_t q_quantize_vec(int64_t n, const float* x, float inv_scale, T* y) {
  if constexpr (!detail::kQQuantizeLanes || !detail::kQVecStorable<T>) {
    return q_quantize(n, x, inv_scale, y);
  } else {
    int64_t saturated = 0;
    const int64_t bulk = n - n % kQLanes;
    for (int64_t i = 0; i < bulk; i += kQLanes) {
      q_vec_store(y + i, detail::q_quantize_lanes<T>(x + i, inv_scale, &saturated));
    }
    return saturated + q_quantize(n - bulk, x + bulk, inv_scale, y + bulk);
  }
}

// q_concat_part, kQLanes lanes at a time: a part of at least kQLanes columns
// row by row (q_rescale_vec into its columns); a narrower part (a Concat of
// [.., 1] operands) on x's contiguous elements, kQLanes at a time, each lane
// then stored to its own row and column.
template <class TIn, class TOut>
void q_concat_part_vec(int64_t outer, int64_t part, int64_t row, int64_t column, const TIn* x,
                       QuantizedMultiplier m, TOut* y) {
  if constexpr (!detail::kQVecStorable<TOut> || sizeof(TIn) > 2) {
    q_concat_part(outer, part, row, column, x, m, y);
  } else {
    if (part >= kQLanes) {
      for (int64_t o = 0; o < outer; ++o)
        q_rescale_vec(part, x + o * part, m, y + o * row + column);
      return;
    }
    if (part <= 0) return;
    const QLanePlan plan = q_lane_plan_small(m);
    if (part == 1) {  // a column of [outer, 1]: each lane to its own row, through a buffer
      const int64_t bulk = outer - outer % kQLanes;
      TOut* column_0 = y + column;
      for (int64_t o = 0; o < bulk; o += kQLanes) {
        TOut lanes[kQLanes];
        q_vec_store(lanes, q_vec_saturate<TOut>(q_vec_multiply(q_vec_load(x + o), plan)));
        for (int l = 0; l < kQLanes; ++l) column_0[(o + l) * row] = lanes[l];
      }
      for (int64_t o = bulk; o < outer; ++o) {
        column_0[o * row] =
            saturate_symmetric<TOut>(multiply_small_by_quantized_multiplier(int32_t{x[o]}, m));
      }
      return;
    }
    const int64_t count = outer * part;
    // The bulk's end computed once (as q_leaky_relu_vec: with `e + kQLanes <= count` GCC 12
    // warns, -Werror, that the int16 -> int16 tail loop overflows e at a size with no tail).
    const int64_t bulk = count - count % kQLanes;
    int64_t o = 0, i = 0;  // the next element of x is (o, i)
    for (int64_t e = 0; e < bulk; e += kQLanes) {
      const QI32Vec v = q_vec_saturate<TOut>(q_vec_multiply(q_vec_load(x + e), plan));
      for (int l = 0; l < kQLanes; ++l) {
        y[o * row + column + i] = static_cast<TOut>(v[l]);
        if (++i == part) {
          i = 0;
          ++o;
        }
      }
    }
    for (int64_t t = bulk; t < count; ++t) {
      y[o * row + column + i] =
          saturate_symmetric<TOut>(multiply_small_by_quantized_multiplier(int32_t{x[t]}, m));
      if (++i == part) {
        i = 0;
        ++o;
      }
    }
  }
}

}  // namespace i2x::kernels
