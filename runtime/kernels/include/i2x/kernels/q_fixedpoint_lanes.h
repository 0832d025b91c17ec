// Lane-wise forms of q_fixedpoint.h on the target's native int32 vector (GCC
// vector extensions, like simd.h for floats): the same functions, bit for
// bit, for SIMD kernels (ISA tag `vec`: AVX-512, AVX2, NEON, armv7 NEON or
// plain lanes, chosen at build time). A multiplier that is the same for
// every lane is "planned" once (shifts resolved and clamped, the one
// saturating case of VQRDMULH known); q_vec_multiply then is compare /
// select, the high half of a 32 x 32 -> 64-bit product (VQRDMULH on NEON,
// VPMULDQ on the even and odd lanes on x86) and shifts. Every result equals
// the scalar helper's for every int32 input (q_fixedpoint_lanes_test.cc).
#pragma once

#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <utility>

#include "i2x/kernels/q_fixedpoint.h"

#if defined(__AVX2__) || defined(__AVX512F__)
#include <immintrin.h>
#elif defined(__ARM_NEON)
#include <arm_neon.h>
#endif

namespace i2x::kernels {

#if defined(__AVX512F__)
// GCC 12's unmasked AVX-512 intrinsics pass an "undefined" vector that
// -Wuninitialized then reports at every inlined use (GCC PR 105593); their
// zero-masking forms with every lane selected are the same instructions'
// results without it.
inline constexpr __mmask8 kQAll64 = 0xFF;
inline constexpr __mmask16 kQAll32 = 0xFFFF;
inline __m512i q_mm512_mul_epi32(__m512i a, __m512i b) {
  return _mm512_maskz_mul_epi32(kQAll64, a, b);
}
inline __m512i q_mm512_srli_epi64(__m512i a, unsigned s) {
  return _mm512_maskz_srli_epi64(kQAll64, a, s);
}
inline __m512i q_mm512_slli_epi64(__m512i a, unsigned s) {
  return _mm512_maskz_slli_epi64(kQAll64, a, s);
}
inline __m512i q_mm512_srl_epi64(__m512i a, __m128i s) {
  return _mm512_maskz_srl_epi64(kQAll64, a, s);
}
inline __m512i q_mm512_sll_epi64(__m512i a, __m128i s) {
  return _mm512_maskz_sll_epi64(kQAll64, a, s);
}
inline __m512i q_mm512_sra_epi64(__m512i a, __m128i s) {
  return _mm512_maskz_sra_epi64(kQAll64, a, s);
}
inline __m512i q_mm512_min_epi32(__m512i a, __m512i b) {
  return _mm512_maskz_min_epi32(kQAll32, a, b);
}
inline __m512i q_mm512_max_epi32(__m512i a, __m512i b) {
  return _mm512_maskz_max_epi32(kQAll32, a, b);
}
#endif

#if defined(__AVX512F__)
inline constexpr int kQLanes = 16;
#elif defined(__AVX2__)
inline constexpr int kQLanes = 8;
#else
inline constexpr int kQLanes = 4;
#endif

using QI32Vec = int32_t __attribute__((vector_size(kQLanes * sizeof(int32_t))));

// kQLanes values of T (int8, uint8, int16, int32) as one narrow vector
// (an attribute on a dependent type would be ignored: one alias per type).
namespace detail {
template <class T>
struct QVecOfT;
template <>
struct QVecOfT<int8_t> {
  using type = int8_t __attribute__((vector_size(kQLanes)));
};
template <>
struct QVecOfT<uint8_t> {
  using type = uint8_t __attribute__((vector_size(kQLanes)));
};
template <>
struct QVecOfT<int16_t> {
  using type = int16_t __attribute__((vector_size(kQLanes * 2)));
};
template <>
struct QVecOfT<int32_t> {
  using type = QI32Vec;
};
}  // namespace detail
template <class T>
using QVecOf = typename detail::QVecOfT<T>::type;

// Loads kQLanes values of T from p (unaligned) widened to int32 lanes. On x86 the widening is
// one VPMOVSX / VPMOVZX: GCC 12 lowers __builtin_convertvector of a 16-lane int8 vector to about
// 80 scalar instructions on AVX-512 (NEON's SXTL / UXTL it finds itself).
template <class T>
inline QI32Vec q_vec_load(const T* p) {
  if constexpr (sizeof(T) == sizeof(int32_t)) {
    QI32Vec v;
    std::memcpy(&v, p, sizeof(v));
    return v;
  }
#if defined(__AVX512F__)
  if constexpr (std::is_same_v<T, int8_t>) {
    return reinterpret_cast<QI32Vec>(
        _mm512_maskz_cvtepi8_epi32(kQAll32, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p))));
  } else if constexpr (std::is_same_v<T, uint8_t>) {
    return reinterpret_cast<QI32Vec>(
        _mm512_maskz_cvtepu8_epi32(kQAll32, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p))));
  } else if constexpr (std::is_same_v<T, int16_t>) {
    return reinterpret_cast<QI32Vec>(_mm512_maskz_cvtepi16_epi32(
        kQAll32, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p))));
  }
#elif defined(__AVX2__)
  if constexpr (std::is_same_v<T, int8_t>) {
    return reinterpret_cast<QI32Vec>(
        _mm256_cvtepi8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
  } else if constexpr (std::is_same_v<T, uint8_t>) {
    return reinterpret_cast<QI32Vec>(
        _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
  } else if constexpr (std::is_same_v<T, int16_t>) {
    return reinterpret_cast<QI32Vec>(
        _mm256_cvtepi16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p))));
  }
#endif
  QVecOf<T> v;
  std::memcpy(&v, p, sizeof(v));
  return __builtin_convertvector(v, QI32Vec);
}

// Stores the int32 lanes of v narrowed to T (each lane must fit T).
template <class T>
inline void q_vec_store(T* p, QI32Vec v) {
  if constexpr (sizeof(T) == sizeof(int32_t)) {
    std::memcpy(p, &v, sizeof(v));
  } else {
    const QVecOf<T> n = __builtin_convertvector(v, QVecOf<T>);
    std::memcpy(p, &n, sizeof(n));
  }
}

inline QI32Vec q_vec_splat(int32_t x) { return QI32Vec{} + x; }

// multiply_by_quantized_multiplier (or its small form) for one multiplier,
// resolved: x -> rounding_divide_by_pot(SRDHM(saturating_left_shift(x,
// left), multiplier), right) with left and right clamped to [0, 31].
struct QLanePlan {
  int32_t left = 0;
  int32_t multiplier = 0;
  int32_t right = 0;
  int32_t above = 0;           // x > above saturates the left shift to INT32_MAX
  int32_t below = 0;           // x < below saturates it to INT32_MIN
  int32_t round_shift = 0;     // right - 1 (0 when right is 0)
  int32_t round_mask = 0;      // 1 when right > 0: bit right - 1 rounds up
  bool min_times_min = false;  // multiplier == INT32_MIN: SRDHM(INT32_MIN, .) saturates
};

inline QLanePlan q_lane_plan_shifts(int32_t left, int32_t multiplier, int32_t right) {
  left = left < 0 ? 0 : (left > 31 ? 31 : left);
  right = right < 0 ? 0 : (right > 31 ? 31 : right);
  QLanePlan p;
  p.left = left;
  p.multiplier = multiplier;
  p.right = right;
  p.above = std::numeric_limits<int32_t>::max() >> left;
  p.below = std::numeric_limits<int32_t>::min() >> left;
  p.round_shift = right > 0 ? right - 1 : 0;
  p.round_mask = right > 0 ? 1 : 0;
  p.min_times_min = multiplier == std::numeric_limits<int32_t>::min();
  return p;
}

// The plan of multiply_by_quantized_multiplier(., m).
inline QLanePlan q_lane_plan(QuantizedMultiplier m) {
  return q_lane_plan_shifts(m.shift > 0 ? m.shift : 0, m.multiplier, m.shift > 0 ? 0 : -m.shift);
}

// The plan of multiply_small_by_quantized_multiplier(., m).
inline QLanePlan q_lane_plan_small(QuantizedMultiplier m) {
  const int32_t h = small_multiplier_headroom(m);
  return q_lane_plan_shifts((m.shift > 0 ? m.shift : 0) + h, m.multiplier,
                            (m.shift > 0 ? 0 : -m.shift) + h);
}

// An upper bound of |result| of the plan over |x| <= x_max (x_max <= 2^31):
// min(|x| 2^left, 2^31) |multiplier| 2^-31 2^-right, plus one unit for each
// of the two roundings.
inline int64_t q_lane_bound(const QLanePlan& p, int64_t x_max) {
  const int64_t m = p.multiplier < 0 ? -int64_t{p.multiplier} : int64_t{p.multiplier};
  const int64_t limit = int64_t{1} << 31;
  const int64_t shifted = (x_max << p.left) > limit ? limit : (x_max << p.left);
  return ((shifted * m) >> (31 + p.right)) + 2;
}

// saturating_left_shift(x, p.left), lane-wise (an unsigned shift is the
// two's complement result wherever it does not saturate).
inline QI32Vec q_vec_left_shift(QI32Vec x, const QLanePlan& p) {
#if defined(__ARM_NEON)
  // VQSHL is saturating_left_shift itself.
  return reinterpret_cast<QI32Vec>(vqshlq_s32(reinterpret_cast<int32x4_t>(x), vdupq_n_s32(p.left)));
#else
  using U = uint32_t __attribute__((vector_size(sizeof(QI32Vec))));
  const QI32Vec shifted = reinterpret_cast<QI32Vec>(reinterpret_cast<U>(x) << p.left);
  const QI32Vec low = x < p.below ? q_vec_splat(std::numeric_limits<int32_t>::min()) : shifted;
  return x > p.above ? q_vec_splat(std::numeric_limits<int32_t>::max()) : low;
#endif
}

// saturating_rounding_doubling_high_mul(a, b) lane-wise for one b: bits
// 31..62 of a * b + 2^30 (exact in 64 bits), INT32_MIN * INT32_MIN
// saturated to INT32_MAX (VQRDMULH does that itself).
inline QI32Vec q_vec_srdhm(QI32Vec a, int32_t b, bool min_times_min) {
#if defined(__AVX512F__)
  const __m512i va = reinterpret_cast<__m512i>(a);
  const __m512i vb = _mm512_set1_epi32(b);
  const __m512i half = _mm512_set1_epi64(int64_t{1} << 30);
  const __m512i even = _mm512_add_epi64(q_mm512_mul_epi32(va, vb), half);
  const __m512i odd = _mm512_add_epi64(q_mm512_mul_epi32(q_mm512_srli_epi64(va, 32), vb), half);
  // even >> 31 leaves bits 31..62 in the low half; odd << 1 in the high half.
  const __m512i r =
      _mm512_mask_blend_epi32(0xAAAA, q_mm512_srli_epi64(even, 31), q_mm512_slli_epi64(odd, 1));
  QI32Vec out = reinterpret_cast<QI32Vec>(r);
#elif defined(__AVX2__)
  const __m256i va = reinterpret_cast<__m256i>(a);
  const __m256i vb = _mm256_set1_epi32(b);
  const __m256i half = _mm256_set1_epi64x(int64_t{1} << 30);
  const __m256i even = _mm256_add_epi64(_mm256_mul_epi32(va, vb), half);
  const __m256i odd = _mm256_add_epi64(_mm256_mul_epi32(_mm256_srli_epi64(va, 32), vb), half);
  const __m256i r =
      _mm256_blend_epi32(_mm256_srli_epi64(even, 31), _mm256_slli_epi64(odd, 1), 0xAA);
  QI32Vec out = reinterpret_cast<QI32Vec>(r);
#elif defined(__ARM_NEON)
  static_cast<void>(min_times_min);  // VQRDMULH saturates that case itself
  return reinterpret_cast<QI32Vec>(vqrdmulhq_s32(reinterpret_cast<int32x4_t>(a), vdupq_n_s32(b)));
#else
  static_cast<void>(min_times_min);  // the scalar helper saturates that case itself
  QI32Vec out;
  for (int i = 0; i < kQLanes; ++i) out[i] = saturating_rounding_doubling_high_mul(a[i], b);
  return out;
#endif
#if defined(__AVX2__) || defined(__AVX512F__)
  if (min_times_min) {
    out = a == std::numeric_limits<int32_t>::min()
              ? q_vec_splat(std::numeric_limits<int32_t>::max())
              : out;
  }
  return out;
#endif
}

// saturating_rounding_doubling_high_mul(a[i], b[i]) for every lane i.
inline QI32Vec q_vec_srdhm_lanes(QI32Vec a, QI32Vec b) {
#if defined(__ARM_NEON)
  return reinterpret_cast<QI32Vec>(
      vqrdmulhq_s32(reinterpret_cast<int32x4_t>(a), reinterpret_cast<int32x4_t>(b)));
#elif defined(__AVX512F__) || defined(__AVX2__)
#if defined(__AVX512F__)
  const __m512i va = reinterpret_cast<__m512i>(a), vb = reinterpret_cast<__m512i>(b);
  const __m512i half = _mm512_set1_epi64(int64_t{1} << 30);
  const __m512i even = _mm512_add_epi64(q_mm512_mul_epi32(va, vb), half);
  const __m512i odd = _mm512_add_epi64(
      q_mm512_mul_epi32(q_mm512_srli_epi64(va, 32), q_mm512_srli_epi64(vb, 32)), half);
  const QI32Vec high = reinterpret_cast<QI32Vec>(
      _mm512_mask_blend_epi32(0xAAAA, q_mm512_srli_epi64(even, 31), q_mm512_slli_epi64(odd, 1)));
#else
  const __m256i va = reinterpret_cast<__m256i>(a), vb = reinterpret_cast<__m256i>(b);
  const __m256i half = _mm256_set1_epi64x(int64_t{1} << 30);
  const __m256i even = _mm256_add_epi64(_mm256_mul_epi32(va, vb), half);
  const __m256i odd = _mm256_add_epi64(
      _mm256_mul_epi32(_mm256_srli_epi64(va, 32), _mm256_srli_epi64(vb, 32)), half);
  const QI32Vec high = reinterpret_cast<QI32Vec>(
      _mm256_blend_epi32(_mm256_srli_epi64(even, 31), _mm256_slli_epi64(odd, 1), 0xAA));
#endif
  constexpr int32_t kMin = std::numeric_limits<int32_t>::min();
  return ((a == kMin) & (b == kMin)) ? q_vec_splat(std::numeric_limits<int32_t>::max()) : high;
#else
  QI32Vec out;
  for (int i = 0; i < kQLanes; ++i) out[i] = saturating_rounding_doubling_high_mul(a[i], b[i]);
  return out;
#endif
}

// rounding_divide_by_pot(x, p.right): (x >> right) + bit right - 1 of x.
inline QI32Vec q_vec_rounding_shift(QI32Vec x, const QLanePlan& p) {
#if defined(__ARM_NEON)
  // VRSHL by -right is rounding_divide_by_pot itself (no intermediate overflow).
  return reinterpret_cast<QI32Vec>(
      vrshlq_s32(reinterpret_cast<int32x4_t>(x), vdupq_n_s32(-p.right)));
#else
  return (x >> p.right) + ((x >> p.round_shift) & p.round_mask);
#endif
}

// rounding_divide_by_pot(x, E) for a constant E in [1, 31].
template <int E>
inline QI32Vec q_vec_rounding_shift_by(QI32Vec x) {
  static_assert(E >= 1 && E <= 31);
  return (x >> E) + ((x >> (E - 1)) & 1);
}

// multiply_by_quantized_multiplier(x, m) (or the small form, per the plan).
inline QI32Vec q_vec_multiply(QI32Vec x, const QLanePlan& p) {
  return q_vec_rounding_shift(q_vec_srdhm(q_vec_left_shift(x, p), p.multiplier, p.min_times_min),
                              p);
}

// q_vec_multiply(x, p) where no lane of x saturates the left shift (the
// caller proves |x| 2^left <= 2^31 with x * 2^left >= -2^31, and p.left <= 30):
// on x86 the shift folds into the 64-bit product, SRDHM(x 2^l, m) = bits
// 31 - l .. 62 - l of x m + 2^(30 - l) (the same integer, as x 2^l m + 2^30
// = (x m + 2^(30 - l)) 2^l), saving the shift and its saturation selects.
// (kMinTimesMin false: the caller knows p.multiplier is not INT32_MIN.)
template <bool kMinTimesMin = true>
inline QI32Vec q_vec_multiply_unsaturated(QI32Vec x, const QLanePlan& p) {
#if defined(__AVX512F__) || defined(__AVX2__)
  if (p.left > 30) return q_vec_multiply(x, p);
  const int shift = 31 - p.left;
#if defined(__AVX512F__)
  const __m512i vx = reinterpret_cast<__m512i>(x);
  const __m512i vm = _mm512_set1_epi32(p.multiplier);
  const __m512i half = _mm512_set1_epi64(int64_t{1} << (30 - p.left));
  const __m512i even = _mm512_add_epi64(q_mm512_mul_epi32(vx, vm), half);
  const __m512i odd = _mm512_add_epi64(q_mm512_mul_epi32(q_mm512_srli_epi64(vx, 32), vm), half);
  QI32Vec high = reinterpret_cast<QI32Vec>(
      _mm512_mask_blend_epi32(0xAAAA, q_mm512_srl_epi64(even, _mm_cvtsi32_si128(shift)),
                              q_mm512_sll_epi64(odd, _mm_cvtsi32_si128(32 - shift))));
#else
  const __m256i vx = reinterpret_cast<__m256i>(x);
  const __m256i vm = _mm256_set1_epi32(p.multiplier);
  const __m256i half = _mm256_set1_epi64x(int64_t{1} << (30 - p.left));
  const __m256i even = _mm256_add_epi64(_mm256_mul_epi32(vx, vm), half);
  const __m256i odd = _mm256_add_epi64(_mm256_mul_epi32(_mm256_srli_epi64(vx, 32), vm), half);
  QI32Vec high = reinterpret_cast<QI32Vec>(
      _mm256_blend_epi32(_mm256_srl_epi64(even, _mm_cvtsi32_si128(shift)),
                         _mm256_sll_epi64(odd, _mm_cvtsi32_si128(32 - shift)), 0xAA));
#endif
  if (kMinTimesMin && p.min_times_min) {
    using U = uint32_t __attribute__((vector_size(sizeof(QI32Vec))));
    const QI32Vec shifted = reinterpret_cast<QI32Vec>(reinterpret_cast<U>(x) << p.left);
    high = shifted == std::numeric_limits<int32_t>::min()
               ? q_vec_splat(std::numeric_limits<int32_t>::max())
               : high;
  }
  return q_vec_rounding_shift(high, p);
#else
  return q_vec_multiply(x, p);
#endif
}

// Whether q_vec_multiply_unsaturated may take every x in [lo, hi] (lo <= 0
// <= hi, |lo|, hi <= 2^31): x 2^left stays within int32.
inline bool q_lane_unsaturated(const QLanePlan& p, int64_t lo, int64_t hi) {
  return p.left <= 30 && (hi << p.left) <= std::numeric_limits<int32_t>::max() &&
         ((-lo) << p.left) <= (int64_t{1} << 31);
}

// Per-lane multipliers (one per channel): the plan of each lane's
// multiplier as vectors, and the same three steps with per-lane shifts.
struct QLaneVecPlan {
  QI32Vec left, multiplier, right, above, below, round_shift, round_mask, min_times_min;
};

// Lane i follows m[i * m_stride] (q_lane_plan of it).
inline QLaneVecPlan q_lane_vec_plan(const QuantizedMultiplier* m, int64_t m_stride) {
  QLaneVecPlan v;
  for (int i = 0; i < kQLanes; ++i) {
    const QLanePlan p = q_lane_plan(m[i * m_stride]);
    v.left[i] = p.left;
    v.multiplier[i] = p.multiplier;
    v.right[i] = p.right;
    v.above[i] = p.above;
    v.below[i] = p.below;
    v.round_shift[i] = p.round_shift;
    v.round_mask[i] = p.round_mask;
    v.min_times_min[i] = p.min_times_min ? -1 : 0;
  }
  return v;
}

// multiply_by_quantized_multiplier(x[i], m[i]) for every lane i.
inline QI32Vec q_vec_multiply_lanes(QI32Vec x, const QLaneVecPlan& p) {
#if defined(__ARM_NEON)
  const int32x4_t shifted =
      vqshlq_s32(reinterpret_cast<int32x4_t>(x), reinterpret_cast<int32x4_t>(p.left));
  const int32x4_t high = vqrdmulhq_s32(shifted, reinterpret_cast<int32x4_t>(p.multiplier));
  return reinterpret_cast<QI32Vec>(vrshlq_s32(high, reinterpret_cast<int32x4_t>(-p.right)));
#else
  using U = uint32_t __attribute__((vector_size(sizeof(QI32Vec))));
  const QI32Vec raw =
      reinterpret_cast<QI32Vec>(reinterpret_cast<U>(x) << reinterpret_cast<U>(p.left));
  const QI32Vec low = x < p.below ? q_vec_splat(std::numeric_limits<int32_t>::min()) : raw;
  const QI32Vec a = x > p.above ? q_vec_splat(std::numeric_limits<int32_t>::max()) : low;
#if defined(__AVX512F__) || defined(__AVX2__)
#if defined(__AVX512F__)
  const __m512i va = reinterpret_cast<__m512i>(a), vb = reinterpret_cast<__m512i>(p.multiplier);
  const __m512i half = _mm512_set1_epi64(int64_t{1} << 30);
  const __m512i even = _mm512_add_epi64(q_mm512_mul_epi32(va, vb), half);
  const __m512i odd = _mm512_add_epi64(
      q_mm512_mul_epi32(q_mm512_srli_epi64(va, 32), q_mm512_srli_epi64(vb, 32)), half);
  QI32Vec high = reinterpret_cast<QI32Vec>(
      _mm512_mask_blend_epi32(0xAAAA, q_mm512_srli_epi64(even, 31), q_mm512_slli_epi64(odd, 1)));
#else
  const __m256i va = reinterpret_cast<__m256i>(a), vb = reinterpret_cast<__m256i>(p.multiplier);
  const __m256i half = _mm256_set1_epi64x(int64_t{1} << 30);
  const __m256i even = _mm256_add_epi64(_mm256_mul_epi32(va, vb), half);
  const __m256i odd = _mm256_add_epi64(
      _mm256_mul_epi32(_mm256_srli_epi64(va, 32), _mm256_srli_epi64(vb, 32)), half);
  QI32Vec high = reinterpret_cast<QI32Vec>(
      _mm256_blend_epi32(_mm256_srli_epi64(even, 31), _mm256_slli_epi64(odd, 1), 0xAA));
#endif
  high = (p.min_times_min & (a == std::numeric_limits<int32_t>::min()))
             ? q_vec_splat(std::numeric_limits<int32_t>::max())
             : high;
#else
  QI32Vec high;
  for (int i = 0; i < kQLanes; ++i)
    high[i] = saturating_rounding_doubling_high_mul(a[i], p.multiplier[i]);
#endif
  return (high >> p.right) + ((high >> p.round_shift) & p.round_mask);
#endif
}

// Both roundings of q_vec_multiply in one 64-bit shift where the caller
// bounds its inputs (|x| <= x_max) so that x 2^left never saturates and no
// multiplier is INT32_MIN: then, with p = x * multiplier exact in 64 bits,
//   rounding_divide_by_pot(SRDHM(x 2^l, m), e) = (p + 2^(30-l) + [e > 0]
//   2^(30-l+e)) >> (31 - l + e)
// (SRDHM(x 2^l, m) = floor((p + 2^(30-l)) / 2^(31-l)) for l <= 30, and
// nested floor divisions by powers of two compose). x86 only (VPMULDQ on the
// even and odd lanes, one 64-bit shift each: AVX-512's VPSRAVQ, AVX2's
// logical shift of p + add + 2^62, less 2^(62 - shift), where |p| < 2^61);
// `ok` false (q_vec_multiply_lanes instead) elsewhere or outside the bounds:
// NEON has VQRDMULH + VRSHL, two instructions already.
struct QLaneFusedPlan {
  bool ok = false;
  // >= 0 where every lane's multiplier is 2^30 and its shift s = 31 - l + e
  // is at most 30: then 2^s divides x 2^30 and the addend is below 2^s, so
  // the result is exactly x 2^(30 - s), one shift (a Mul by 1, an Add's
  // larger operand).
  int32_t exact_shift = -1;
  QI32Vec multiplier{};
#if defined(__AVX512F__)
  __m512i add[2], shift[2];  // even, odd lanes
#elif defined(__AVX2__)
  __m256i add[2], shift[2], less[2];
#endif
};

// The fused form of the plan plan_of(i) on lane i, for inputs |x| <= x_max.
template <class PlanOf>
inline QLaneFusedPlan q_lane_fused_plan_of(const PlanOf& plan_of, int64_t x_max) {
  QLaneFusedPlan f;
#if defined(__AVX512F__) || defined(__AVX2__)
#if defined(__AVX2__) && !defined(__AVX512F__)
  if (x_max > (int64_t{1} << 29)) return f;  // the offset form needs |p| + add < 2^62
#endif
  alignas(64) int64_t add[2][kQLanes / 2], shift[2][kQLanes / 2];
#if !defined(__AVX512F__)
  alignas(64) int64_t less[2][kQLanes / 2];
#endif
  int64_t exact = -2;  // -2: no lane yet; -1: some lane is not a power of two
  for (int i = 0; i < kQLanes; ++i) {
    const QLanePlan p = plan_of(i);
    if (p.min_times_min || p.left > 30 || (x_max << p.left) > std::numeric_limits<int32_t>::max())
      return f;
    f.multiplier[i] = p.multiplier;
    const int64_t a = (int64_t{1} << (30 - p.left)) +
                      (p.right > 0 ? int64_t{1} << (30 - p.left + p.right) : int64_t{0});
    const int64_t s = 31 - p.left + p.right;
    const int64_t lane_exact = p.multiplier == (int32_t{1} << 30) && s <= 30 ? 30 - s : -1;
    exact = exact == -2 || exact == lane_exact ? lane_exact : -1;
#if defined(__AVX512F__)
    add[i % 2][i / 2] = a;
#else
    add[i % 2][i / 2] = a + (int64_t{1} << 62);  // p + add >= 0: a logical shift is floor
    less[i % 2][i / 2] = int64_t{1} << (62 - s);
#endif
    shift[i % 2][i / 2] = s;
  }
  for (int h = 0; h < 2; ++h) {
#if defined(__AVX512F__)
    f.add[h] = _mm512_load_si512(add[h]);
    f.shift[h] = _mm512_load_si512(shift[h]);
#else
    f.add[h] = _mm256_load_si256(reinterpret_cast<const __m256i*>(add[h]));
    f.shift[h] = _mm256_load_si256(reinterpret_cast<const __m256i*>(shift[h]));
    f.less[h] = _mm256_load_si256(reinterpret_cast<const __m256i*>(less[h]));
#endif
  }
  f.exact_shift = static_cast<int32_t>(exact < 0 ? -1 : exact);
  f.ok = true;
#else
  static_cast<void>(plan_of);
  static_cast<void>(x_max);
#endif
  return f;
}

// The plan of m[i * m_stride] (q_lane_plan, or q_lane_plan_small when
// `small`) on lane i, for inputs |x| <= x_max.
inline QLaneFusedPlan q_lane_fused_plan(const QuantizedMultiplier* m, int64_t m_stride, bool small,
                                        int64_t x_max) {
  return q_lane_fused_plan_of(
      [&](int i) {
        return small ? q_lane_plan_small(m[i * m_stride]) : q_lane_plan(m[i * m_stride]);
      },
      x_max);
}

// One multiplier on every lane.
inline QLaneFusedPlan q_lane_fused_plan(QuantizedMultiplier m, bool small, int64_t x_max) {
  return q_lane_fused_plan(&m, 0, small, x_max);
}

// One plan on every lane (e.g. a multiplier after a left shift the caller
// proves exact: q_lane_plan_shifts(pre + left, multiplier, right)).
inline QLaneFusedPlan q_lane_fused_plan(const QLanePlan& p, int64_t x_max) {
  return q_lane_fused_plan_of([&](int) { return p; }, x_max);
}

// The plan's multiply (f.ok must hold). The exact shift is the caller's to
// take (a branch here, inlined into a row loop, became a select of both).
inline QI32Vec q_vec_multiply_fused(QI32Vec x, const QLaneFusedPlan& f) {
#if defined(__AVX512F__)
  const __m512i vx = reinterpret_cast<__m512i>(x), vm = reinterpret_cast<__m512i>(f.multiplier);
  const __m512i even = _mm512_maskz_srav_epi64(
      kQAll64, _mm512_add_epi64(q_mm512_mul_epi32(vx, vm), f.add[0]), f.shift[0]);
  const __m512i odd = _mm512_maskz_srav_epi64(
      kQAll64,
      _mm512_add_epi64(q_mm512_mul_epi32(q_mm512_srli_epi64(vx, 32), q_mm512_srli_epi64(vm, 32)),
                       f.add[1]),
      f.shift[1]);
  return reinterpret_cast<QI32Vec>(
      _mm512_mask_blend_epi32(0xAAAA, even, q_mm512_slli_epi64(odd, 32)));
#elif defined(__AVX2__)
  const __m256i vx = reinterpret_cast<__m256i>(x), vm = reinterpret_cast<__m256i>(f.multiplier);
  const __m256i even = _mm256_sub_epi64(
      _mm256_srlv_epi64(_mm256_add_epi64(_mm256_mul_epi32(vx, vm), f.add[0]), f.shift[0]),
      f.less[0]);
  const __m256i odd = _mm256_sub_epi64(
      _mm256_srlv_epi64(
          _mm256_add_epi64(_mm256_mul_epi32(_mm256_srli_epi64(vx, 32), _mm256_srli_epi64(vm, 32)),
                           f.add[1]),
          f.shift[1]),
      f.less[1]);
  return reinterpret_cast<QI32Vec>(_mm256_blend_epi32(even, _mm256_slli_epi64(odd, 32), 0xAA));
#else
  static_cast<void>(f);
  return x;  // unreachable: f.ok is false without x86 SIMD
#endif
}

// saturate_symmetric<T>(x) lane-wise (T int8, int16 or int32).
// The lane-wise minimum and maximum (one instruction on every SIMD ISA; GCC
// keeps a vector select as compare and blend).
inline QI32Vec q_vec_min(QI32Vec a, QI32Vec b) {
#if defined(__AVX512F__)
  return reinterpret_cast<QI32Vec>(
      q_mm512_min_epi32(reinterpret_cast<__m512i>(a), reinterpret_cast<__m512i>(b)));
#elif defined(__AVX2__)
  return reinterpret_cast<QI32Vec>(
      _mm256_min_epi32(reinterpret_cast<__m256i>(a), reinterpret_cast<__m256i>(b)));
#elif defined(__ARM_NEON)
  return reinterpret_cast<QI32Vec>(
      vminq_s32(reinterpret_cast<int32x4_t>(a), reinterpret_cast<int32x4_t>(b)));
#else
  return a < b ? a : b;
#endif
}
inline QI32Vec q_vec_max(QI32Vec a, QI32Vec b) {
#if defined(__AVX512F__)
  return reinterpret_cast<QI32Vec>(
      q_mm512_max_epi32(reinterpret_cast<__m512i>(a), reinterpret_cast<__m512i>(b)));
#elif defined(__AVX2__)
  return reinterpret_cast<QI32Vec>(
      _mm256_max_epi32(reinterpret_cast<__m256i>(a), reinterpret_cast<__m256i>(b)));
#elif defined(__ARM_NEON)
  return reinterpret_cast<QI32Vec>(
      vmaxq_s32(reinterpret_cast<int32x4_t>(a), reinterpret_cast<int32x4_t>(b)));
#else
  return a > b ? a : b;
#endif
}

template <class T>
inline QI32Vec q_vec_saturate(QI32Vec x) {
  constexpr int32_t kMax = kQMax<T>;
  return q_vec_max(q_vec_min(x, q_vec_splat(kMax)), q_vec_splat(-kMax));
}

// saturate_symmetric<int32_t>(int64 a + b) without 64-bit lanes: the
// wrapped sum, or +-INT32_MAX where it wrapped (both operands had the sign
// the sum lost), INT32_MIN clamped to -INT32_MAX.
inline QI32Vec q_vec_add_saturated(QI32Vec a, QI32Vec b) {
  using U = uint32_t __attribute__((vector_size(sizeof(QI32Vec))));
  const QI32Vec sum = reinterpret_cast<QI32Vec>(reinterpret_cast<U>(a) + reinterpret_cast<U>(b));
  // Overflow iff a and b share a sign the sum does not: (a ^ sum) & (b ^ sum) < 0.
  const QI32Vec wrapped = ((a ^ sum) & (b ^ sum)) < 0;
  constexpr int32_t kMax = std::numeric_limits<int32_t>::max();
  const QI32Vec wrapped_value = a < 0 ? q_vec_splat(-kMax) : q_vec_splat(kMax);
  return wrapped ? wrapped_value : q_vec_saturate<int32_t>(sum);
}

// The lanes of v summed (exact for int32 sums that do not overflow).
inline int32_t q_vec_sum(QI32Vec v) {
  using U = uint32_t __attribute__((vector_size(sizeof(QI32Vec))));
  const U u = reinterpret_cast<U>(v);
  uint32_t s = 0;
  for (int i = 0; i < kQLanes; ++i) s += u[i];
  return static_cast<int32_t>(s);
}

namespace detail {

// Lane i of q_vec_fold_pairs<Width>: the low (high) half of block i / (Width
// / 2) of a and b laid side by side (simd.h's fold_index, for int lanes).
constexpr int q_fold_index(int lane, int width, bool high) {
  const int half = width / 2;
  const int block = lane / half;
  return block * width + (high ? half : 0) + lane % half;
}

template <int Width, bool High, size_t... Lane>
inline QI32Vec q_fold_pick(QI32Vec a, QI32Vec b, std::index_sequence<Lane...>) {
  return __builtin_shufflevector(a, b, q_fold_index(static_cast<int>(Lane), Width, High)...);
}

template <int Width>
inline QI32Vec q_fold_pairs(QI32Vec a, QI32Vec b) {
  using Lanes = std::make_index_sequence<kQLanes>;
  return q_fold_pick<Width, false>(a, b, Lanes{}) + q_fold_pick<Width, true>(a, b, Lanes{});
}

template <int Width>
inline QI32Vec q_fold_to_lanes(QI32Vec v) {
  if constexpr (Width == 1) {
    return v;
  } else {
    return q_fold_to_lanes<Width / 2>(q_fold_pairs<Width>(v, v));
  }
}

template <int N, int Width>
inline QI32Vec q_reduce_blocks(const QI32Vec* v) {
  if constexpr (N == 1) {
    return q_fold_to_lanes<Width>(v[0]);
  } else {
    QI32Vec folded[N / 2];
    for (int i = 0; i < N / 2; ++i) folded[i] = q_fold_pairs<Width>(v[2 * i], v[2 * i + 1]);
    return q_reduce_blocks<N / 2, Width / 2>(folded);
  }
}

}  // namespace detail

// Lane i of the result is the sum of the lanes of v[i] (lanes from N on are
// unspecified), N a power of two up to kQLanes: about N shuffles and adds for
// all N sums (exact int32 sums: the order does not matter).
template <int N>
inline QI32Vec q_vec_reduce_each(const QI32Vec (&v)[N]) {
  static_assert(N >= 1 && N <= kQLanes && (N & (N - 1)) == 0, "N is a power of two");
  return detail::q_reduce_blocks<N, kQLanes>(v);
}

}  // namespace i2x::kernels
