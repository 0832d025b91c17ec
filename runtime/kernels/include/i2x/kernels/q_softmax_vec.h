// q_softmax_row for short rows, the same arguments and exactly its bits
// (q_softmax_vec_test.cc), cheaper per element: each exp is computed once
// (the reference computes it for the sum and again for the output), the
// row's multiplier is planned once and applied without branches, the
// normalisation shift comes from the sum's bit width. Rows longer than
// kQSoftmaxRowOnceMax take the reference.
#pragma once

#include <cstdint>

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

}  // namespace i2x::kernels
