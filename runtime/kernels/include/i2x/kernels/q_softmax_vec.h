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

// q_exp_neg_q4_12 lane-wise: the two table entries loaded per lane, their
// SRDHM on the lanes.
inline QI32Vec q_vec_exp_neg_q4_12(QI32Vec t) {
  const QI32Vec clamped = q_vec_min(q_vec_max(t, QI32Vec{}), q_vec_splat(65535));
  QI32Vec high, low;
  for (int i = 0; i < kQLanes; ++i) {
    high[i] = kQExpHigh[clamped[i] >> 8];
    low[i] = kQExpLow[clamped[i] & 255];
  }
  return t >= 65536 ? QI32Vec{} : q_vec_srdhm_lanes(high, low);
}

// H softmax rows at once, interleaved as w[e * H + h] (e < keys; kQLanes
// a multiple of H; w writable up to the next multiple of kQLanes), kept
// where keep[e] != 0: each row exactly q_softmax_row(keys, w + h, H, keep, 1,
// p, w + h, H). Lane i of a vector is head i % H of key (base + i) / H.
template <int H>
void q_softmax_rows_interleaved(int64_t keys, int16_t* w, const uint8_t* keep, const QSoftmax& p) {
  static_assert(kQLanes % H == 0);
  bool any = false;
  for (int64_t e = 0; e < keys; ++e) any = any || keep[e] != 0;
  if (keys <= 0) return;
  if (!any || keys > kQSoftmaxRowOnceMax) {  // uniform rows (or long ones): row by row
    for (int h = 0; h < H; ++h) q_softmax_row_once(keys, w + h, H, keep, 1, p, w + h, H);
    return;
  }
  const int64_t n = keys * H;
  const int64_t padded = (n + kQLanes - 1) / kQLanes * kQLanes;
  for (int64_t i = n; i < padded; ++i) w[i] = 0;
  auto kept_lanes = [&](int64_t base) {
    QI32Vec k;
    for (int i = 0; i < kQLanes; ++i) k[i] = base + i < n && keep[(base + i) / H] != 0 ? -1 : 0;
    return k;
  };
  constexpr int32_t kMin = std::numeric_limits<int32_t>::min();
  QI32Vec lane_max = q_vec_splat(kMin);
  for (int64_t base = 0; base < padded; base += kQLanes) {
    const QI32Vec x = q_vec_load(w + base);
    lane_max = kept_lanes(base) ? q_vec_max(lane_max, x) : lane_max;
  }
  QI32Vec max = q_vec_splat(kMin);  // lane i: the max of head i % H over its kept keys
  for (int i = 0; i < kQLanes; ++i) {
    for (int j = i % H; j < kQLanes; j += H) max[i] = lane_max[j] > max[i] ? lane_max[j] : max[i];
  }
  const QLanePlan to_arg = q_lane_plan(p.to_arg);
  int32_t e[kQSoftmaxRowOnceMax * H + kQLanes];
  for (int64_t base = 0; base < padded; base += kQLanes) {
    const QI32Vec t = q_vec_multiply(max - q_vec_load(w + base), to_arg);
    const QI32Vec v = kept_lanes(base) ? q_vec_exp_neg_q4_12(t) : QI32Vec{};
    std::memcpy(e + base, &v, sizeof(v));
  }
  int64_t sum[H] = {};  // each < 2^8 * 2^31
  for (int64_t i = 0; i < n; ++i) sum[i % H] += e[i];
  QuantizedMultiplier unused[kQLanes];
  QLaneVecPlan out = q_lane_vec_plan(unused, 0);
  for (int h = 0; h < H; ++h) {
    const int bits = 64 - __builtin_clzll(static_cast<uint64_t>(sum[h]));  // sum >= 2^30
    const int32_t k = bits > 31 ? bits - 31 : 0;
    const int32_t r = static_cast<int32_t>((int64_t{32767} << 46) / (sum[h] >> k));
    const QLanePlan plan = q_lane_plan_shifts(0, r, 15 + k);
    for (int i = h; i < kQLanes; i += H) {
      out.left[i] = plan.left;
      out.multiplier[i] = plan.multiplier;
      out.right[i] = plan.right;
      out.above[i] = plan.above;
      out.below[i] = plan.below;
      out.round_shift[i] = plan.round_shift;
      out.round_mask[i] = plan.round_mask;
      out.min_times_min[i] = plan.min_times_min ? -1 : 0;
    }
  }
  for (int64_t base = 0; base < padded; base += kQLanes) {
    QI32Vec v;
    std::memcpy(&v, e + base, sizeof(v));
    q_vec_store(w + base, q_vec_saturate<int16_t>(q_vec_multiply_lanes(v, out)));
  }
}

}  // namespace i2x::kernels
