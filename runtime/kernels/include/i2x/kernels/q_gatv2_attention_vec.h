// q_gatv2_attention's SIMD variant (ISA tag `vec`: q_fixedpoint_lanes.h's
// native int32 vectors), the same arguments and exactly the reference's bits
// (q_gatv2_attention_vec_test.cc). What makes the reference slow and what
// this does instead, each step the same integers:
// - the query term M_q(q_d) does not depend on the key: once per query, not
//   once per (query, key); the key terms, where the key rows do not depend on
//   the query (every query of a batch row reads the same keys), once per
//   batch row and key for all its queries;
// - every multiply_by_quantized_multiplier is one of a few multipliers fixed
//   per call: planned once, then applied kQLanes lanes at a time (with the
//   left shift folded into the product where the inputs' range proves it
//   cannot saturate);
// - the three-term sum is saturated in int64 in the reference; here it is
//   plain int32 because the call first proves from the multipliers that no
//   sum can leave (-2^31, 2^31) (q_lane_bound; otherwise the reference runs);
// - on AVX-512 the LeakyReLU of a negative wide sum, its rounding and the narrowing shift by 8
//   are one 64-bit product, addend and arithmetic shift (q_gatv2_leaky_z: nested floor
//   divisions compose), where the multiplier allows it;
// - the score dot product and the value sums are int32 vector MACs (every
//   sum exact, so the order does not matter; VPMADDWD / VPDPWSSD on x86);
// - where only one of two key sources depends on the query (the spatial attention: the
//   neighbour's row per mode, the edge per batch row), the other's term once per batch row;
//   the query-dependent one, where the generator made its wide terms once per element
//   (QGatv2Rows::wide, q_gatv2_widen_keys_vec), read from there;
// - the scores of kQLanes / H keys reduced into one vector, requantized and stored at once
//   (one per-lane multiply for 4 keys on AVX-512, not one per key with 12 of 16 lanes idle);
// - the softmax: the H rows of a query at once on lanes (q_softmax_rows_interleaved);
// - on x86 z saturated as two vectors are packed to int16, and on AVX-512 the int8 / int16 value
//   rows summed two keys per VPDPWSSD (q_gatv2_values_pair);
// - a query with every key masked (a padding agent's) weighs every key the
//   same: no score, one sum of its value rows times that weight, shared by
//   the batch row's other such queries when the value rows are too.
#pragma once

#include <cstdint>
#include <limits>
#include <type_traits>

#include "i2x/kernels/q_fixedpoint_lanes.h"
#include "i2x/kernels/q_gatv2.h"
#include "i2x/kernels/q_softmax_vec.h"

namespace i2x::kernels {

namespace detail {

// The most magnitude an int8 / int16 row value has (-128 / -32768 included).
template <class T>
inline constexpr int64_t kQAbsMax = -int64_t{std::numeric_limits<T>::min()};

// A bound of |three-term sum| of q_gatv2_attention over every input; when it
// is at most INT32_MAX the sum is exact in int32 and its saturation the identity.
template <class TQ, class TK>
int64_t q_gatv2_sum_bound(const QGatv2Params& p, int key_count) {
  int64_t bound = q_lane_bound(q_lane_plan(p.query_to_wide), kQAbsMax<TQ>) +
                  q_lane_bound(q_lane_plan(p.key_to_wide[0]), kQAbsMax<TK>);
  if (key_count > 1) bound += q_lane_bound(q_lane_plan(p.key_to_wide[1]), kQAbsMax<TK>);
  return bound;
}

// A planned multiplier and whether its inputs are proven not to saturate its
// left shift (then the cheaper q_vec_multiply_unsaturated gives the same bits).
struct QGatv2Lane {
  QLanePlan plan;
  bool unsaturated = false;
  QGatv2Lane(QuantizedMultiplier m, int64_t lo, int64_t hi)
      : plan(q_lane_plan(m)), unsaturated(q_lane_unsaturated(plan, lo, hi)) {}
  QI32Vec operator()(QI32Vec x) const {
    return unsaturated ? q_vec_multiply_unsaturated(x, plan) : q_vec_multiply(x, plan);
  }
};

template <class T>
QGatv2Lane q_gatv2_lane(QuantizedMultiplier m) {
  return QGatv2Lane(m, std::numeric_limits<T>::min(), std::numeric_limits<T>::max());
}

// Whether source r's row for (b, q, e) is the same for every q.
template <class T>
bool q_gatv2_same_for_every_query(const QGatv2Rows<T>& r) {
  return r.stride[1] == 0 && (r.index == nullptr || r.index_stride[1] == 0);
}

// The score dot product z . W[:, h] two chunks at a time where x86 has
// VPMADDWD: z (int16 range) of chunks c and c + 1 packed to int16 (the
// packing interleaves 128-bit blocks; W is packed the same way, and an
// exact sum does not mind the order), one multiply-add of pairs per 2 chunks.
#if defined(__AVX512BW__) || (defined(__AVX2__) && !defined(__AVX512F__))
inline constexpr bool kQGatv2PairedDot = true;
inline QI32Vec q_gatv2_pack16(QI32Vec a, QI32Vec b) {
#if defined(__AVX512BW__)
  return reinterpret_cast<QI32Vec>(
      _mm512_packs_epi32(reinterpret_cast<__m512i>(a), reinterpret_cast<__m512i>(b)));
#else
  return reinterpret_cast<QI32Vec>(
      _mm256_packs_epi32(reinterpret_cast<__m256i>(a), reinterpret_cast<__m256i>(b)));
#endif
}
inline QI32Vec q_gatv2_madd16(QI32Vec a, QI32Vec b) {
#if defined(__AVX512BW__)
  return reinterpret_cast<QI32Vec>(
      _mm512_madd_epi16(reinterpret_cast<__m512i>(a), reinterpret_cast<__m512i>(b)));
#else
  return reinterpret_cast<QI32Vec>(
      _mm256_madd_epi16(reinterpret_cast<__m256i>(a), reinterpret_cast<__m256i>(b)));
#endif
}
// acc + madd16(a, b): one VPDPWSSD where the build has AVX-512 VNNI (the
// same exact sums: no product pair of int16 x int8 values can saturate).
// saturate16 of the int32 lanes of a and b, packed as pack16 does: VPACKSSDW saturates to
// [-32768, 32767], one VPMAXSW per two vectors makes it saturate_symmetric's [-32767, 32767].
inline QI32Vec q_gatv2_saturate_pack16(QI32Vec a, QI32Vec b) {
#if defined(__AVX512BW__)
  return reinterpret_cast<QI32Vec>(
      _mm512_max_epi16(reinterpret_cast<__m512i>(q_gatv2_pack16(a, b)), _mm512_set1_epi16(-32767)));
#else
  return reinterpret_cast<QI32Vec>(
      _mm256_max_epi16(reinterpret_cast<__m256i>(q_gatv2_pack16(a, b)), _mm256_set1_epi16(-32767)));
#endif
}
inline QI32Vec q_gatv2_dot16(QI32Vec acc, QI32Vec a, QI32Vec b) {
#if defined(__AVX512BW__) && defined(__AVX512VNNI__)
  return reinterpret_cast<QI32Vec>(_mm512_dpwssd_epi32(
      reinterpret_cast<__m512i>(acc), reinterpret_cast<__m512i>(a), reinterpret_cast<__m512i>(b)));
#else
  return acc + q_gatv2_madd16(a, b);
#endif
}
#else
inline constexpr bool kQGatv2PairedDot = false;
inline QI32Vec q_gatv2_pack16(QI32Vec a, QI32Vec) { return a; }
inline QI32Vec q_gatv2_saturate_pack16(QI32Vec a, QI32Vec) { return q_vec_saturate<int16_t>(a); }
inline QI32Vec q_gatv2_madd16(QI32Vec a, QI32Vec b) { return a * b; }
inline QI32Vec q_gatv2_dot16(QI32Vec acc, QI32Vec a, QI32Vec b) { return acc + a * b; }
#endif

// rounding_divide_by_pot(w < 0 ? M_alpha(w) : w, 8) (the reference's LeakyReLU and narrowing
// of the wide sum; z is its saturate16) where a negative lane's SRDHM, M_alpha's rounding shift and
// the shift by 8 are one 64-bit product, addend and arithmetic shift (AVX-512's VPSRAQ): nested
// floor divisions by powers of two compose, floor((floor(a / 2^i) + c) / 2^j) = floor((a + c 2^i) /
// 2^(i + j)), so with P = w m: floor((P + 2^(30-l) + [r > 0] 2^(30-l+r) + 2^(38-l+r)) /
// 2^(39-l+r)). Only where the left shift l cannot saturate, m is not INT32_MIN and the shift is
// in [32, 62] (|P| < 2^62 and the addend stay within int64); `fused` false elsewhere.
struct QGatv2LeakyZ {
  bool fused = false;
  int32_t multiplier = 0;
  int32_t shift = 0;
  int64_t addend = 0;
};

inline QGatv2LeakyZ q_gatv2_leaky_z_plan(const QLanePlan& p, bool unsaturated) {
  QGatv2LeakyZ z;
#if defined(__AVX512F__)
  const int32_t shift = 39 - p.left + p.right;
  if (unsaturated && !p.min_times_min && p.left <= 30 && shift >= 32 && shift <= 62) {
    z.fused = true;
    z.multiplier = p.multiplier;
    z.shift = shift;
    z.addend = (int64_t{1} << (30 - p.left)) + (int64_t{1} << (shift - 1)) +
               (p.right > 0 ? int64_t{1} << (30 - p.left + p.right) : 0);
  }
#else
  static_cast<void>(p);
  static_cast<void>(unsaturated);
#endif
  return z;
}

#if defined(__AVX512F__)
inline QI32Vec q_gatv2_leaky_z(QI32Vec w, const QGatv2LeakyZ& z) {
  const __m512i vx = reinterpret_cast<__m512i>(w);
  const __m512i vm = _mm512_set1_epi32(z.multiplier);
  const __m512i add = _mm512_set1_epi64(z.addend);
  const __m512i even = _mm512_add_epi64(q_mm512_mul_epi32(vx, vm), add);
  const __m512i odd = _mm512_add_epi64(q_mm512_mul_epi32(q_mm512_srli_epi64(vx, 32), vm), add);
  // Even lanes: the quotient in the low half; odd lanes: shifted 32 less, in the high half.
  const QI32Vec negative = reinterpret_cast<QI32Vec>(
      _mm512_mask_blend_epi32(0xAAAA, q_mm512_sra_epi64(even, _mm_cvtsi32_si128(z.shift)),
                              q_mm512_sra_epi64(odd, _mm_cvtsi32_si128(z.shift - 32))));
  return w < 0 ? negative : q_vec_rounding_shift_by<8>(w);
}
#endif

// Whether source r's row for (b, q, e) is the same for every e.
template <class T>
bool q_gatv2_same_for_every_key(const QGatv2Rows<T>& r) {
  return r.stride[2] == 0 && (r.index == nullptr || r.index_stride[2] == 0);
}

// The value sums of int8 / int16 rows two keys per VPDPWSSD (VPMADDWD) on AVX-512: the two rows
// interleaved by VPUNPCKLWD / VPUNPCKHWD (within 128-bit blocks of 8 values, each within one
// head), against the pair of the keys' weights for the block's head. a0 v0 + a1 v1 is exact
// (weights in [0, 32767]), and so is every partial sum (within the reference's bound), so the
// pairing changes no bit. acc[2 j], acc[2 j + 1]: the low / high unpacked halves of values
// [32 j, 32 j + 32), lane 4 L + t standing for value 32 j + 8 L + t (+ 4 in the high half).
#if defined(__AVX512BW__)
template <int D, int H>
inline constexpr bool kQGatv2PairedValues = D % 32 == 0 && (D / H) % 8 == 0 && H <= 4;

// 32 values of an int8 / int16 row as int16 lanes (int8 widened by VPMOVSXBW).
template <class T>
inline __m512i q_gatv2_load32x16(const T* p) {
  if constexpr (std::is_same_v<T, int8_t>) {
    return _mm512_cvtepi8_epi16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)));
  } else {
    return _mm512_loadu_si512(p);
  }
}

template <int D, int H, class T>
inline void q_gatv2_values_pair(QI32Vec* acc, const T* r0, const T* r1, const int16_t* a0,
                                const int16_t* a1) {
  // Lane i of the pairs: (a0[h], a1[h]) for h = i < H (H <= 4 weights read; the caller's
  // weights have padding past the last key).
  const __m512i pairs = _mm512_castsi128_si512(
      _mm_unpacklo_epi16(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(a0)),
                         _mm_loadl_epi64(reinterpret_cast<const __m128i*>(a1))));
  for (int j = 0; j < D / 32; ++j) {
    const QI32Vec head = q_lane_iota([j](int i) { return (32 * j + 8 * (i / 4)) / (D / H); });
    const QI32Vec w =
        reinterpret_cast<QI32Vec>(_mm512_permutexvar_epi32(reinterpret_cast<__m512i>(head), pairs));
    const __m512i x0 = q_gatv2_load32x16(r0 + 32 * j), x1 = q_gatv2_load32x16(r1 + 32 * j);
    acc[2 * j] =
        q_gatv2_dot16(acc[2 * j], reinterpret_cast<QI32Vec>(_mm512_unpacklo_epi16(x0, x1)), w);
    acc[2 * j + 1] =
        q_gatv2_dot16(acc[2 * j + 1], reinterpret_cast<QI32Vec>(_mm512_unpackhi_epi16(x0, x1)), w);
  }
}

// The unpacked sums back in value order: u[c] holds values [16 c, 16 c + 16).
template <int D>
inline void q_gatv2_values_unpack(const QI32Vec* acc, QI32Vec* u) {
  for (int c = 0; c < D / 16; ++c) {
    // Value 16 c + m: block L = 2 (c % 2) + m / 8, t = m % 8, in the low (t < 4) or high half.
    const QI32Vec from = q_lane_iota([c](int m) {
      const int t = m % 8;
      return (t < 4 ? 0 : 16) + 4 * (2 * (c % 2) + m / 8) + t % 4;
    });
    u[c] = reinterpret_cast<QI32Vec>(_mm512_permutex2var_epi32(
        reinterpret_cast<__m512i>(acc[2 * (c / 2)]), reinterpret_cast<__m512i>(from),
        reinterpret_cast<__m512i>(acc[2 * (c / 2) + 1])));
  }
}
#else
template <int D, int H>
inline constexpr bool kQGatv2PairedValues = false;
#endif

}  // namespace detail

// The keys whose key terms one batch row caches when they do not depend on the query.
inline constexpr int64_t kQGatv2VecCachedKeys = 32;

// wide[i] = multiply_by_quantized_multiplier(x[i], m) for i < n (exactly: the lanes' plan is the
// scalar's): a key source's wide terms once per element (QGatv2Rows::wide), where the attention
// would make them once per (query, key) pair that reads the row.
template <class T>
void q_gatv2_widen_keys_vec(int64_t n, const T* x, QuantizedMultiplier m, int32_t* wide) {
  const detail::QGatv2Lane lane = detail::q_gatv2_lane<T>(m);
  const int64_t vectors = n / kQLanes;
  for (int64_t v = 0; v < vectors; ++v) {
    q_vec_store(wide + v * kQLanes, lane(q_vec_load(x + v * kQLanes)));
  }
  for (int64_t i = vectors * kQLanes; i < n; ++i) {
    wide[i] = multiply_by_quantized_multiplier(x[i], m);
  }
}

template <int D, int H, class TQ, class TK, class TV, class TO>
int64_t q_gatv2_attention_vec(const QGatv2Shape& s, const TQ* query,
                              const QGatv2Operands<TK, TV>& ops, const int8_t* score_weight,
                              const uint8_t* mask, const int16_t* bias, const QGatv2Params& p,
                              TO* out) {
  constexpr int kHeadDim = D / H;
  constexpr int kChunks = D / kQLanes;
  if constexpr (D % kQLanes != 0) {
    return q_gatv2_attention<D, H>(s, query, ops, score_weight, mask, bias, p, out);
  } else {
    const int64_t keys = s.keys < kQGatv2MaxKeys ? s.keys : kQGatv2MaxKeys;
    const int64_t sum_bound = detail::q_gatv2_sum_bound<TQ, TK>(p, ops.key_count);
    if (keys <= 0 || sum_bound > std::numeric_limits<int32_t>::max()) {
      return q_gatv2_attention<D, H>(s, query, ops, score_weight, mask, bias, p, out);
    }
    static constexpr TK kKeyZeros[D] = {};
    const detail::QGatv2Lane lane_q = detail::q_gatv2_lane<TQ>(p.query_to_wide);
    const detail::QGatv2Lane lane_k0 = detail::q_gatv2_lane<TK>(p.key_to_wide[0]);
    const detail::QGatv2Lane lane_k1 = detail::q_gatv2_lane<TK>(p.key_to_wide[1]);
    const detail::QGatv2Lane lane_alpha(p.alpha, -sum_bound, sum_bound);
    const QLanePlan plan_v0 = q_lane_plan(p.value_to_wide[0]);
    const QLanePlan plan_v1 = q_lane_plan(p.value_to_wide[1]);
    // The score weight per head as int32 lanes: weight[h][c] = W[c * kQLanes + i, h].
    QI32Vec weight[H][kChunks];
    for (int h = 0; h < H; ++h) {
      for (int c = 0; c < kChunks; ++c) {
        for (int i = 0; i < kQLanes; ++i) weight[h][c][i] = score_weight[(c * kQLanes + i) * H + h];
      }
    }
    constexpr bool kPaired = detail::kQGatv2PairedDot && kChunks % 2 == 0;
    QI32Vec weight16[H][kChunks / 2 + 1];
    for (int h = 0; h < H; ++h) {
      for (int c = 0; c + 1 < kChunks; c += 2) {
        weight16[h][c / 2] = detail::q_gatv2_pack16(weight[h][c], weight[h][c + 1]);
      }
    }
    QI32Vec cache[kQGatv2VecCachedKeys][kChunks];
    // wide (+)= M_ki(row) of key source i (precomputed where the source has its wide terms).
    auto add_term = [&](int i, const TK* row, bool add, QI32Vec* wide) {
      const QGatv2Rows<TK>& r = ops.key[i];
      const detail::QGatv2Lane& lane = i == 0 ? lane_k0 : lane_k1;
      for (int c = 0; c < kChunks; ++c) {
        const QI32Vec t = r.wide != nullptr ? q_vec_load(r.wide + (row - r.data) + c * kQLanes)
                                            : lane(q_vec_load(row + c * kQLanes));
        wide[c] = add ? wide[c] + t : t;
      }
    };
    // M_k0(k0) + M_k1(k1) for (b, q, e) (M(0) = 0 for an absent or
    // out-of-range row, which is counted); the sum fits int32 (sum_bound).
    auto key_term = [&](int64_t b, int64_t q, int64_t e, QI32Vec* wide) -> int64_t {
      const TK* k0 = detail::q_gatv2_row(ops.key[0], b, q, e);
      const TK* k1 = ops.key_count > 1 ? detail::q_gatv2_row(ops.key[1], b, q, e) : kKeyZeros;
      const int64_t bad = (k0 == nullptr ? 1 : 0) + (k1 == nullptr ? 1 : 0);
      if (k0 != nullptr) {
        add_term(0, k0, false, wide);
      } else {
        for (int c = 0; c < kChunks; ++c) wide[c] = QI32Vec{};
      }
      if (ops.key_count > 1 && k1 != nullptr) add_term(1, k1, true, wide);
      return bad;
    };
    // The out-of-range key indices of (b, q, e) (key_term's count alone).
    auto key_index_errors = [&](int64_t b, int64_t q, int64_t e) -> int64_t {
      int64_t n = detail::q_gatv2_row(ops.key[0], b, q, e) == nullptr ? 1 : 0;
      if (ops.key_count > 1) n += detail::q_gatv2_row(ops.key[1], b, q, e) == nullptr ? 1 : 0;
      return n;
    };
    const bool cached = s.queries > 1 && keys <= kQGatv2VecCachedKeys &&
                        detail::q_gatv2_same_for_every_query(ops.key[0]) &&
                        (ops.key_count < 2 || detail::q_gatv2_same_for_every_query(ops.key[1]));
    // Else, where one of two key sources does not depend on the query (the spatial attention's
    // edge keys: the neighbour's row is per mode, the edge per batch row), that source's term
    // alone is cached per batch row and key (`cache`), the other's made per (query, key).
    int shared = -1;
    if (!cached && s.queries > 1 && keys <= kQGatv2VecCachedKeys && ops.key_count > 1) {
      if (detail::q_gatv2_same_for_every_query(ops.key[1])) {
        shared = 1;
      } else if (detail::q_gatv2_same_for_every_query(ops.key[0])) {
        shared = 0;
      }
    }
    const detail::QGatv2Lane& lane_shared = shared == 0 ? lane_k0 : lane_k1;
    // The shared source's term of (b, e) (M(0) = 0 for an absent or out-of-range row).
    // Whether the shared source's gather index of (b, e) is out of range (the same for every q).
    uint8_t shared_bad[kQGatv2VecCachedKeys];
    auto shared_term = [&](int64_t b, int64_t e, QI32Vec* wide) {
      const TK* k = detail::q_gatv2_row(ops.key[shared], b, 0, e);
      shared_bad[e] = k == nullptr ? 1 : 0;
      for (int c = 0; c < kChunks; ++c) {
        wide[c] = k != nullptr ? lane_shared(q_vec_load(k + c * kQLanes)) : QI32Vec{};
      }
    };
    // key_term of (b, q, e) from the cached shared term (the same sum, integers in any order).
    auto key_term_partial = [&](int64_t b, int64_t q, int64_t e, QI32Vec* wide) -> int64_t {
      const TK* own = detail::q_gatv2_row(ops.key[1 - shared], b, q, e);
      const int64_t bad = (own == nullptr ? 1 : 0) + shared_bad[e];
      for (int c = 0; c < kChunks; ++c) wide[c] = cache[e][c];
      if (own != nullptr) add_term(1 - shared, own, true, wide);
      return bad;
    };
    // All H scores of a key in one vector where H is a power of two that fits.
    constexpr bool kScoreLanes = H <= kQLanes && (H & (H - 1)) == 0;
    constexpr int kGroup = kScoreLanes ? kQLanes / H : 1;  // keys whose scores share a vector
    QuantizedMultiplier score_m[kQLanes] = {};
    for (int i = 0; i < kQLanes; ++i) score_m[i] = p.score_requant[kScoreLanes ? i % H : 0];
    const QLaneVecPlan score_plan = q_lane_vec_plan(score_m, 1);
    int64_t bad = 0;
    // weights[e * H + h]: the scores, then (in place) the softmax weights;
    // kQLanes of padding for the vector store of the last key's H scores.
    int16_t weights[kQGatv2MaxKeys * H + kQLanes];
    uint8_t keep[kQGatv2MaxKeys];
    const int16_t uniform = q_softmax_uniform_weight(keys);
    // out_d from the value sums u.
    auto store_out = [&](const QI32Vec(&u)[2][kChunks], TO* o) {
      for (int c = 0; c < kChunks; ++c) {
        const QI32Vec w =
            q_vec_add_saturated(q_vec_multiply(u[0][c], plan_v0), q_vec_multiply(u[1][c], plan_v1));
        q_vec_store(o + c * kQLanes, q_vec_saturate<TO>(q_vec_rounding_shift_by<8>(w)));
      }
    };
    // The output of a query of batch row b with no key kept: every weight is
    // `uniform`, so u = uniform * sum_e row_e (exact: uniform * keys <= 32767
    // + keys, as the reference's sum); absent or out-of-range rows add zeros.
    auto uniform_values = [&](int64_t b, int64_t q, TO* o) {
      QI32Vec u[2][kChunks] = {};
      for (int v = 0; v < ops.value_count && v < 2; ++v) {
        const bool one_row = detail::q_gatv2_same_for_every_key(ops.value[v]);
        QI32Vec sum[kChunks] = {};
        for (int64_t e = 0; e < (one_row ? 1 : keys); ++e) {
          const TV* row = detail::q_gatv2_row(ops.value[v], b, q, e);
          if (row == nullptr) continue;
          for (int c = 0; c < kChunks; ++c) sum[c] += q_vec_load(row + c * kQLanes);
        }
        const int32_t weight = static_cast<int32_t>(one_row ? keys * uniform : uniform);
        for (int c = 0; c < kChunks; ++c) u[v][c] = sum[c] * weight;
      }
      store_out(u, o);
    };
    // The value sums of source v, two keys at a time (detail::q_gatv2_values_pair), over the keys
    // with a weight and a row (a weightless key, every masked one, and an absent or out-of-range
    // row add nothing); an odd last key pairs with itself at weight 0.
    auto paired_values = [&](int v, int64_t b, int64_t q, QI32Vec* u) {
#if defined(__AVX512BW__)
      if constexpr (detail::kQGatv2PairedValues<D, H> && sizeof(TV) <= 2) {
        static constexpr int16_t kNoWeights[8] = {};
        const TV* rows[kQGatv2MaxKeys];
        const int16_t* a[kQGatv2MaxKeys];
        int64_t n = 0;
        for (int64_t e = 0; e < keys; ++e) {
          bool weightless = true;
          for (int h = 0; h < H; ++h) weightless = weightless && weights[e * H + h] == 0;
          const TV* row = weightless ? nullptr : detail::q_gatv2_row(ops.value[v], b, q, e);
          rows[n] = row;
          a[n] = weights + e * H;
          n += row != nullptr ? 1 : 0;
        }
        QI32Vec acc[kChunks] = {};
        for (int64_t i = 0; i < n; i += 2) {
          const bool two = i + 1 < n;
          detail::q_gatv2_values_pair<D, H>(acc, rows[i], two ? rows[i + 1] : rows[i], a[i],
                                            two ? a[i + 1] : kNoWeights);
        }
        detail::q_gatv2_values_unpack<D>(acc, u);
      }
#else
      static_cast<void>(v);
      static_cast<void>(b);
      static_cast<void>(q);
      static_cast<void>(u);
#endif
    };
    // A query with every key masked weighs every key the same (uniform):
    // its output depends on the value rows alone, the same for every such
    // query of a batch row when no value row depends on the query.
    bool values_shared = true;
    for (int v = 0; v < ops.value_count && v < 2; ++v) {
      values_shared = values_shared && detail::q_gatv2_same_for_every_query(ops.value[v]);
    }
    // The loop nest, instantiated for the LeakyReLU multiply (a cheaper one
    // where the wide sums' range allows it; the same bits either way).
    auto attend = [&](auto to_z) {
      for (int64_t b = 0; b < s.batch; ++b) {
        // The batch row's key terms, computed at its first query with a key
        // kept (padding agents have none); their index errors count per query.
        bool cache_ready = false;
        if (cached) {
          for (int64_t e = 0; e < keys; ++e) bad += s.queries * key_index_errors(b, 0, e);
        }
        const TO* uniform_out = nullptr;  // the batch row's first fully masked output
        for (int64_t q = 0; q < s.queries; ++q) {
          const TQ* qrow = query + b * s.query_stride[0] + q * s.query_stride[1];
          TO* o = out + (b * s.queries + q) * D;
          int64_t kept = 0;
          if (mask == nullptr) {
            for (int64_t e = 0; e < keys; ++e) keep[e] = 1;
            kept = keys;
          } else if (s.mask_stride[2] == 1) {  // contiguous: vectorised
            const uint8_t* m = mask + b * s.mask_stride[0] + q * s.mask_stride[1];
            for (int64_t e = 0; e < keys; ++e) {
              keep[e] = m[e] != 0;
              kept += keep[e];
            }
          } else {
            for (int64_t e = 0; e < keys; ++e) {
              keep[e] =
                  mask[b * s.mask_stride[0] + q * s.mask_stride[1] + e * s.mask_stride[2]] != 0;
              kept += keep[e];
            }
          }
          if (kept == 0) {
            if (!cached) {
              for (int64_t e = 0; e < keys; ++e) bad += key_index_errors(b, q, e);
            }
            if (values_shared && uniform_out != nullptr) {
              for (int d = 0; d < D; ++d) o[d] = uniform_out[d];
              continue;
            }
            uniform_values(b, q, o);
            uniform_out = o;
            continue;
          }
          if (cached && !cache_ready) {
            for (int64_t e = 0; e < keys; ++e) key_term(b, 0, e, cache[e]);
            cache_ready = true;
          } else if (shared >= 0 && !cache_ready) {
            for (int64_t e = 0; e < keys; ++e) shared_term(b, e, cache[e]);
            cache_ready = true;
          }
          QI32Vec wide_q[kChunks];
          for (int c = 0; c < kChunks; ++c) {
            wide_q[c] = lane_q(q_vec_load(qrow + c * kQLanes));
          }
          // kGroup keys' H scores at a time: their sums reduced into one vector (lane g * H + h:
          // key e0 + g, head h), requantized, biased and stored together.
          for (int64_t e0 = 0; e0 < keys; e0 += kGroup) {
            QI32Vec acc[kGroup * H] = {};  // |z W| <= 2^22 per product
            for (int g = 0; g < kGroup && e0 + g < keys; ++g) {
              const int64_t e = e0 + g;
              if (!keep[e]) {
                // A masked key's score changes nothing (it weighs 0, whatever its score): only
                // its gather indices are counted, as the reference does.
                if (!cached) bad += key_index_errors(b, q, e);
                continue;
              }
              QI32Vec own[kChunks];
              const QI32Vec* wide_k = cache[cached ? e : 0];
              if (shared >= 0) {
                bad += key_term_partial(b, q, e, own);
                wide_k = own;
              } else if (!cached) {
                bad += key_term(b, q, e, own);
                wide_k = own;
              }
              auto z_of = [&](int c) { return to_z(wide_q[c] + wide_k[c]); };
              QI32Vec* key_acc = acc + g * H;
              if constexpr (kPaired) {
                for (int c = 0; c < kChunks; c += 2) {
                  const QI32Vec zz = detail::q_gatv2_saturate_pack16(z_of(c), z_of(c + 1));
                  for (int h = 0; h < H; ++h) {
                    key_acc[h] = detail::q_gatv2_dot16(key_acc[h], zz, weight16[h][c / 2]);
                  }
                }
              } else {
                for (int c = 0; c < kChunks; ++c) {
                  const QI32Vec z = q_vec_saturate<int16_t>(z_of(c));
                  for (int h = 0; h < H; ++h) key_acc[h] += z * weight[h][c];
                }
              }
            }
            auto bias_at = [&](int64_t e) {
              return b * s.bias_stride[0] + q * s.bias_stride[1] + e * s.bias_stride[2];
            };
            if constexpr (kScoreLanes) {
              QI32Vec score = q_vec_multiply_lanes(q_vec_reduce_each<kGroup * H>(acc), score_plan);
              if (bias != nullptr) {
                QI32Vec add{};
                for (int g = 0; g < kGroup && e0 + g < keys; ++g) {
                  for (int h = 0; h < H; ++h) {
                    add[g * H + h] = bias[bias_at(e0 + g) + h * s.bias_stride[3]];
                  }
                }
                score = q_vec_add_saturated(score, add);
              }
              // Lanes past the last key land in weights' padding.
              q_vec_store(weights + e0 * H, q_vec_saturate<int16_t>(score));
            } else {
              for (int h = 0; h < H; ++h) {
                int64_t score =
                    multiply_by_quantized_multiplier(q_vec_sum(acc[h]), p.score_requant[h]);
                if (bias != nullptr) score += bias[bias_at(e0) + h * s.bias_stride[3]];
                weights[e0 * H + h] = keep[e0] ? saturate_symmetric<int16_t>(score) : int16_t{0};
              }
            }
          }
          if constexpr (kScoreLanes) {
            q_softmax_rows_interleaved<H>(keys, weights, keep, p.softmax);
          } else {
            for (int h = 0; h < H; ++h) {
              q_softmax_row_once(keys, weights + h, H, keep, 1, p.softmax, weights + h, H);
            }
          }
          // Value sums; an absent or out-of-range value row adds zeros (skipped).
          QI32Vec u[2][kChunks] = {};
          for (int v = 0; v < ops.value_count && v < 2; ++v) {
            if (detail::q_gatv2_same_for_every_key(ops.value[v])) {
              // sum_e a_e row = row sum_e a_e (|sum_e a_e| <= 32767 + keys).
              const TV* row = detail::q_gatv2_row(ops.value[v], b, q, 0);
              if (row == nullptr) continue;
              int32_t head_sum[H] = {};
              for (int64_t e = 0; e < keys; ++e) {
                for (int h = 0; h < H; ++h) head_sum[h] += weights[e * H + h];
              }
              for (int c = 0; c < kChunks; ++c) {
                QI32Vec a;
                if constexpr (kHeadDim % kQLanes == 0) {
                  a = q_vec_splat(head_sum[c * kQLanes / kHeadDim]);
                } else {
                  for (int i = 0; i < kQLanes; ++i) a[i] = head_sum[(c * kQLanes + i) / kHeadDim];
                }
                u[v][c] = a * q_vec_load(row + c * kQLanes);
              }
              continue;
            }
            if constexpr (detail::kQGatv2PairedValues<D, H> && sizeof(TV) <= 2) {
              paired_values(v, b, q, u[v]);
              continue;
            }
            for (int64_t e = 0; e < keys; ++e) {
              // A key all of whose weights are 0 (every masked one) adds nothing.
              bool weightless = true;
              for (int h = 0; h < H; ++h) weightless = weightless && weights[e * H + h] == 0;
              if (weightless) continue;
              const TV* row = detail::q_gatv2_row(ops.value[v], b, q, e);
              if (row == nullptr) continue;
              for (int c = 0; c < kChunks; ++c) {
                QI32Vec a;
                if constexpr (kHeadDim % kQLanes == 0) {
                  a = q_vec_splat(weights[e * H + c * kQLanes / kHeadDim]);
                } else {
                  for (int i = 0; i < kQLanes; ++i)
                    a[i] = weights[e * H + (c * kQLanes + i) / kHeadDim];
                }
                u[v][c] += a * q_vec_load(row + c * kQLanes);  // exact: kQGatv2MaxKeys
              }
            }
          }
          store_out(u, o);
        }
      }
    };
    // The wide sum w to z before its saturation: LeakyReLU, then the rounding shift by 8 (z_of;
    // the score loop saturates, on x86 as it packs two vectors to int16).
    const QLanePlan alpha_plan = lane_alpha.plan;
    auto narrow = [](QI32Vec w) { return q_vec_rounding_shift_by<8>(w); };
#if defined(__AVX512F__)
    const detail::QGatv2LeakyZ leaky_z =
        detail::q_gatv2_leaky_z_plan(alpha_plan, lane_alpha.unsaturated);
    if (leaky_z.fused) {
      attend([leaky_z](QI32Vec w) { return detail::q_gatv2_leaky_z(w, leaky_z); });
      return bad;
    }
#endif
    if (lane_alpha.unsaturated && !alpha_plan.min_times_min) {
      attend([alpha_plan, narrow](QI32Vec w) {
        return narrow(w < 0 ? q_vec_multiply_unsaturated<false>(w, alpha_plan) : w);
      });
    } else {
      attend([&lane_alpha, narrow](QI32Vec w) { return narrow(w < 0 ? lane_alpha(w) : w); });
    }
    return bad;
  }
}

}  // namespace i2x::kernels
