// q_softmax_row for short rows, the same arguments and exactly its bits
// (q_softmax_vec_test.cc), cheaper per element: each exp is computed once
// (the reference computes it for the sum and again for the output), the
// row's multiplier is planned once and applied without branches, the
// normalisation shift comes from the sum's bit width. Rows longer than
// kQSoftmaxRowOnceMax take the reference.
#pragma once

#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>

#include "i2x/kernels/q_fixedpoint_lanes.h"
#include "i2x/kernels/q_softmax.h"

namespace i2x::kernels {

inline constexpr int64_t kQSoftmaxRowOnceMax = 256;

namespace detail {

// multiply_by_quantized_multiplier(x, m) for the planned m, one value, no branches.
inline int32_t q_plan_multiply(int32_t x, const QLanePlan& p) {
  const int32_t shifted = static_cast<int32_t>(static_cast<uint32_t>(x) << p.left);
  const int32_t a = x > p.above ? std::numeric_limits<int32_t>::max()
                                : (x < p.below ? std::numeric_limits<int32_t>::min() : shifted);
  const int32_t high = saturating_rounding_doubling_high_mul(a, p.multiplier);
  return (high >> p.right) + ((high >> p.round_shift) & p.round_mask);
}

}  // namespace detail

template <class T>
void q_softmax_row_once(int64_t n, const T* x, int64_t x_stride, const uint8_t* keep,
                        int64_t keep_stride, const QSoftmax& p, int16_t* y, int64_t y_stride) {
  // max - x is taken for masked keys too: exact in int32 for 8- and 16-bit scores only.
  static_assert(sizeof(T) <= 2, "int8 or int16 scores");
  if (n <= 0) return;
  if (n > kQSoftmaxRowOnceMax) {
    q_softmax_row(n, x, x_stride, keep, keep_stride, p, y, y_stride);
    return;
  }
  bool any = false;
  int32_t max = 0;
  for (int64_t i = 0; i < n; ++i) {
    const bool kept = keep == nullptr || keep[i * keep_stride] != 0;
    const int32_t v = x[i * x_stride];
    max = kept && (!any || v > max) ? v : max;
    any = any || kept;
  }
  const QLanePlan plan = q_lane_plan(p.to_arg);
  int32_t e[kQSoftmaxRowOnceMax];
  int64_t sum = 0;  // < 2^8 * 2^31
  for (int64_t i = 0; i < n; ++i) {
    const bool kept = keep == nullptr || keep[i * keep_stride] != 0;
    // No key kept: every key at difference 0 (uniform weights), as the reference.
    const int32_t d = any ? max - int32_t{x[i * x_stride]} : 0;
    const int32_t t = detail::q_plan_multiply(d, plan);
    e[i] = (!any || kept) ? q_exp_neg_q4_12(t) : 0;
    sum += e[i];
  }
  const int bits = 64 - __builtin_clzll(static_cast<uint64_t>(sum));  // sum >= 2^30
  const int32_t k = bits > 31 ? bits - 31 : 0;  // the reference's: (sum >> k) < 2^31
  const int64_t s32 = sum >> k;
  const int32_t r = static_cast<int32_t>((int64_t{32767} << 46) / s32);
  const QLanePlan out = q_lane_plan_shifts(0, r, 15 + k);
  for (int64_t i = 0; i < n; ++i) {
    y[i * y_stride] = saturate_symmetric<int16_t>(detail::q_plan_multiply(e[i], out));
  }
}

#if defined(__AVX512F__)
// table[i] for the lanes i of idx in [0, 256): eight two-source VPERMT2D over the table's 32-entry
// blocks (they read index bits 0 to 4), the block chosen by bits 5, 6 and 7 in three rounds of
// blends. It stands for a VPGATHERDD, about 30 cycles a zmm gather on this host (Zen 4), where
// these are about 20 vector operations.
inline __m512i q_mm512_lookup256(const int32_t* table, __m512i idx) {
  __m512i part[8];
  for (int b = 0; b < 8; ++b) {
    part[b] = _mm512_permutex2var_epi32(_mm512_loadu_si512(table + 32 * b), idx,
                                        _mm512_loadu_si512(table + 32 * b + 16));
  }
  for (int bit = 0, n = 8; n > 1; ++bit, n /= 2) {
    const __mmask16 upper = _mm512_test_epi32_mask(idx, _mm512_set1_epi32(32 << bit));
    for (int b = 0; b < n / 2; ++b) {
      part[b] = _mm512_mask_blend_epi32(upper, part[2 * b], part[2 * b + 1]);
    }
  }
  return part[0];
}
#endif

// q_exp_neg_q4_12 lane-wise: the two table entries per lane (two-source permutes on AVX-512,
// VPGATHERDD on AVX2, lane loads elsewhere), their SRDHM on the lanes.
inline QI32Vec q_vec_exp_neg_q4_12(QI32Vec t) {
  const QI32Vec clamped = q_vec_min(q_vec_max(t, QI32Vec{}), q_vec_splat(65535));
  const QI32Vec hi_index = clamped >> 8, lo_index = clamped & 255;
  QI32Vec high, low;
#if defined(__AVX512F__)
  high =
      reinterpret_cast<QI32Vec>(q_mm512_lookup256(kQExpHigh, reinterpret_cast<__m512i>(hi_index)));
  low = reinterpret_cast<QI32Vec>(q_mm512_lookup256(kQExpLow, reinterpret_cast<__m512i>(lo_index)));
#elif defined(__AVX2__)
  high = reinterpret_cast<QI32Vec>(
      _mm256_i32gather_epi32(kQExpHigh, reinterpret_cast<__m256i>(hi_index), 4));
  low = reinterpret_cast<QI32Vec>(
      _mm256_i32gather_epi32(kQExpLow, reinterpret_cast<__m256i>(lo_index), 4));
#else
  for (int i = 0; i < kQLanes; ++i) {
    high[i] = kQExpHigh[hi_index[i]];
    low[i] = kQExpLow[lo_index[i]];
  }
#endif
  return t >= 65536 ? QI32Vec{} : q_vec_srdhm_lanes(high, low);
}

namespace detail {

// floor(32767 * 2^46 / s32) for s32 in [2^30, 2^31), exactly: the binary64
// quotient is within one unit of the true one, the remainder corrects it
// (a 64-bit integer division is about 40 cycles; this about 15).
inline int32_t q_softmax_reciprocal(int64_t s32) {
  constexpr int64_t kNum = int64_t{32767} << 46;
  int64_t q = static_cast<int64_t>(static_cast<double>(kNum) / static_cast<double>(s32));
  int64_t rem = kNum - q * s32;
  // One step without branches (its direction is a coin toss: a mispredicted
  // branch per head), then the loops, which then never run.
  const int64_t down = rem < 0 ? 1 : 0, up = rem >= s32 ? 1 : 0;
  q += up - down;
  rem += (down - up) * s32;
  while (rem < 0) {
    --q;
    rem += s32;
  }
  while (rem >= s32) {
    ++q;
    rem -= s32;
  }
  return static_cast<int32_t>(q);
}

// The constant lane vector {f(0), f(1), ...}.
template <class F, size_t... I>
constexpr QI32Vec q_lane_iota(F f, std::index_sequence<I...>) {
  return QI32Vec{static_cast<int32_t>(f(static_cast<int>(I)))...};
}
template <class F>
constexpr QI32Vec q_lane_iota(F f) {
  return q_lane_iota(f, std::make_index_sequence<kQLanes>{});
}

// Lane i of the result is lane (i + Step) % kQLanes of v (__builtin_shufflevector:
// GCC 12 and Clang both have it, unlike GCC's __builtin_shuffle).
template <int Step, size_t... I>
inline QI32Vec q_vec_rotate_lanes(QI32Vec v, std::index_sequence<I...>) {
  return __builtin_shufflevector(v, v, ((static_cast<int>(I) + Step) % kQLanes)...);
}

// Lane i of the result: op over the lanes j of v with j % H == i % H
// (rotations by multiples of H keep a lane's head).
template <int H, int Step = kQLanes / 2, class Op>
inline QI32Vec q_vec_fold_heads(QI32Vec v, Op op) {
  if constexpr (Step >= H) {
    const QI32Vec rotated = q_vec_rotate_lanes<Step>(v, std::make_index_sequence<kQLanes>{});
    return q_vec_fold_heads<H, Step / 2>(op(v, rotated), op);
  } else {
    return v;
  }
}

// keep[(base + i) / H] != 0 for lane i (and base + i < n) as all-ones lanes.
template <int H>
inline QI32Vec q_keep_lanes(const uint8_t* keep, int64_t base, int64_t n) {
#if defined(__AVX512BW__) && defined(__AVX512VL__)
  if constexpr (kQLanes % H == 0) {
    // The kQLanes / H bytes of this vector's keys (masked: never past key n / H).
    const int64_t first = base / H, count = (n - base + H - 1) / H;
    const int64_t take = count < kQLanes / H ? count : kQLanes / H;
    const __m128i bytes =
        _mm_maskz_loadu_epi8(static_cast<__mmask16>((1u << take) - 1), keep + first);
    constexpr QI32Vec kIndex = q_lane_iota([](int i) { return i / H; });
    const QI32Vec k = reinterpret_cast<QI32Vec>(_mm512_permutexvar_epi32(
        reinterpret_cast<__m512i>(kIndex), _mm512_maskz_cvtepu8_epi32(kQAll32, bytes)));
    constexpr QI32Vec kLane = q_lane_iota([](int i) { return i; });
    return (k != 0) & (kLane + static_cast<int32_t>(base) < static_cast<int32_t>(n));
  }
#endif
  QI32Vec k;
  for (int i = 0; i < kQLanes; ++i) k[i] = base + i < n && keep[(base + i) / H] != 0 ? -1 : 0;
  return k;
}

}  // namespace detail

// The weight every one of n keys gets when none is kept (q_softmax_row's
// uniform row: each e = q_exp_neg_q4_12(0)); n in [1, kQSoftmaxMaxAxis].
inline int16_t q_softmax_uniform_weight(int64_t n) {
  const int32_t e = q_exp_neg_q4_12(0);
  const int64_t sum = n * e;  // >= 2^30
  const int bits = 64 - __builtin_clzll(static_cast<uint64_t>(sum));
  const int32_t k = bits > 31 ? bits - 31 : 0;
  const int32_t r = detail::q_softmax_reciprocal(sum >> k);
  return saturate_symmetric<int16_t>(
      rounding_divide_by_pot(saturating_rounding_doubling_high_mul(e, r), 15 + k));
}

// H softmax rows at once, interleaved as w[e * H + h] (e < keys; kQLanes
// a multiple of H; w writable up to the next multiple of kQLanes), kept
// where keep[e] != 0: each row exactly q_softmax_row(keys, w + h, H, keep, 1,
// p, w + h, H). Lane i of a vector is head i % H of key (base + i) / H; the
// max and the sums of a head fold over lanes (exact: the sum of e in two
// 16-bit halves, each lane sum within int32).
template <int H>
void q_softmax_rows_interleaved(int64_t keys, int16_t* w, const uint8_t* keep, const QSoftmax& p) {
  static_assert(kQLanes % H == 0);
  bool any = false;
  for (int64_t e = 0; e < keys; ++e) any = any || keep[e] != 0;
  if (keys <= 0) return;
  if (!any && keys <= kQSoftmaxRowOnceMax) {  // uniform rows
    const int16_t y = q_softmax_uniform_weight(keys);
    for (int64_t i = 0; i < keys * H; ++i) w[i] = y;
    return;
  }
  if (keys > kQSoftmaxRowOnceMax) {  // long rows: row by row
    for (int h = 0; h < H; ++h) q_softmax_row_once(keys, w + h, H, keep, 1, p, w + h, H);
    return;
  }
  const int64_t n = keys * H;
  const int64_t padded = (n + kQLanes - 1) / kQLanes * kQLanes;
  for (int64_t i = n; i < padded; ++i) w[i] = 0;
  constexpr int32_t kMin = std::numeric_limits<int32_t>::min();
  QI32Vec kept[(kQSoftmaxRowOnceMax * H + kQLanes - 1) / kQLanes];
  QI32Vec max = q_vec_splat(kMin);
  for (int64_t base = 0; base < padded; base += kQLanes) {
    kept[base / kQLanes] = detail::q_keep_lanes<H>(keep, base, n);
    max = kept[base / kQLanes] ? q_vec_max(max, q_vec_load(w + base)) : max;
  }
  // Lane i: the max of head i % H over its kept keys.
  max = detail::q_vec_fold_heads<H>(max, [](QI32Vec a, QI32Vec b) { return q_vec_max(a, b); });
  const QLanePlan to_arg = q_lane_plan(p.to_arg);
  QI32Vec e[(kQSoftmaxRowOnceMax * H + kQLanes - 1) / kQLanes];
  QI32Vec sum_high{}, sum_low{};  // lane sums of e >> 16 and e & 0xFFFF: < 2^8 * 2^16
  // |max - w| <= 65535 on every lane (int16 scores and zeroed padding; a kept key in every head):
  // where that proves the left shift cannot saturate, the cheaper multiply gives the same bits.
  auto exps = [&](auto multiply) {
    for (int64_t base = 0; base < padded; base += kQLanes) {
      const QI32Vec t = multiply(max - q_vec_load(w + base));
      const QI32Vec v = kept[base / kQLanes] ? q_vec_exp_neg_q4_12(t) : QI32Vec{};
      e[base / kQLanes] = v;
      sum_high += v >> 16;
      sum_low += v & 0xFFFF;
    }
  };
  if (q_lane_unsaturated(to_arg, -65535, 65535)) {
    exps([&to_arg](QI32Vec x) { return q_vec_multiply_unsaturated(x, to_arg); });
  } else {
    exps([&to_arg](QI32Vec x) { return q_vec_multiply(x, to_arg); });
  }
  auto add = [](QI32Vec a, QI32Vec b) { return a + b; };
  sum_high = detail::q_vec_fold_heads<H>(sum_high, add);
  sum_low = detail::q_vec_fold_heads<H>(sum_low, add);
  // Each head's reciprocal and shift onto its lanes by selects (lane stores into a vector
  // read back whole would stall its store forwarding, once per query).
  constexpr QI32Vec kHead = detail::q_lane_iota([](int i) { return i % H; });
  QI32Vec multiplier{}, shift{};
  for (int h = 0; h < H; ++h) {
    const int64_t sum = int64_t{sum_high[h]} * 65536 + sum_low[h];  // >= 2^30
    const int bits = 64 - __builtin_clzll(static_cast<uint64_t>(sum));
    const int32_t k = bits > 31 ? bits - 31 : 0;
    const int32_t r = detail::q_softmax_reciprocal(sum >> k);
    multiplier = kHead == h ? q_vec_splat(r) : multiplier;
    shift = kHead == h ? q_vec_splat(15 + k) : shift;
  }
  // y = saturate(rounding_divide_by_pot(SRDHM(e, r), 15 + k)); r in (2^30, 2^31).
  for (int64_t base = 0; base < padded; base += kQLanes) {
    const QI32Vec high = q_vec_srdhm_lanes(e[base / kQLanes], multiplier);
    const QI32Vec y = (high >> shift) + ((high >> (shift - 1)) & 1);
    q_vec_store(w + base, q_vec_saturate<int16_t>(y));
  }
}

}  // namespace i2x::kernels
