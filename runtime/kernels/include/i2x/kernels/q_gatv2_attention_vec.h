// q_gatv2_attention's SIMD variant (ISA tag `vec`: q_fixedpoint_lanes.h's
// native int32 vectors), the same arguments and exactly the reference's bits
// (q_gatv2_attention_vec_test.cc). What makes the reference slow and what
// this does instead, each step the same integers:
// - the query term M_q(q_d) does not depend on the key: once per query, not
//   once per (query, key);
// - every multiply_by_quantized_multiplier is one of a few multipliers fixed
//   per call: planned once, then applied kQLanes lanes at a time;
// - the three-term sum is saturated in int64 in the reference; here it is
//   plain int32 because the call first proves from the multipliers that no
//   sum can leave (-2^31, 2^31) (q_lane_bound; otherwise the reference runs);
// - the score dot product and the value sums are int32 vector MACs (every
//   sum exact, so the order does not matter);
// - the softmax is q_softmax_row itself (H short rows per query).
#pragma once

#include <cstdint>

#include "i2x/kernels/q_fixedpoint_lanes.h"
#include "i2x/kernels/q_gatv2.h"

namespace i2x::kernels {

namespace detail {

// The most magnitude an int8 / int16 row value has (-128 / -32768 included).
template <class T>
inline constexpr int64_t kQAbsMax = -int64_t{std::numeric_limits<T>::min()};

// Whether the three-term sum of q_gatv2_attention stays exact in int32 for
// every input, so its saturation is the identity.
template <class TQ, class TK>
bool q_gatv2_sum_fits(const QGatv2Params& p, int key_count) {
  int64_t bound = q_lane_bound(q_lane_plan(p.query_to_wide), kQAbsMax<TQ>) +
                  q_lane_bound(q_lane_plan(p.key_to_wide[0]), kQAbsMax<TK>);
  if (key_count > 1) bound += q_lane_bound(q_lane_plan(p.key_to_wide[1]), kQAbsMax<TK>);
  return bound <= std::numeric_limits<int32_t>::max();
}

}  // namespace detail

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
    if (keys <= 0 || !detail::q_gatv2_sum_fits<TQ, TK>(p, ops.key_count)) {
      return q_gatv2_attention<D, H>(s, query, ops, score_weight, mask, bias, p, out);
    }
    static constexpr TK kKeyZeros[D] = {};
    const QLanePlan plan_q = q_lane_plan(p.query_to_wide);
    const QLanePlan plan_k0 = q_lane_plan(p.key_to_wide[0]);
    const QLanePlan plan_k1 = q_lane_plan(p.key_to_wide[1]);
    const QLanePlan plan_alpha = q_lane_plan(p.alpha);
    const QLanePlan plan_v0 = q_lane_plan(p.value_to_wide[0]);
    const QLanePlan plan_v1 = q_lane_plan(p.value_to_wide[1]);
    // The score weight per head as int32 lanes: weight[h][c] = W[c * kQLanes + i, h].
    QI32Vec weight[H][kChunks];
    for (int h = 0; h < H; ++h) {
      for (int c = 0; c < kChunks; ++c) {
        for (int i = 0; i < kQLanes; ++i) weight[h][c][i] = score_weight[(c * kQLanes + i) * H + h];
      }
    }
    int64_t bad = 0;
    int16_t weights[H][kQGatv2MaxKeys];
    uint8_t keep[kQGatv2MaxKeys];
    for (int64_t b = 0; b < s.batch; ++b) {
      for (int64_t q = 0; q < s.queries; ++q) {
        const TQ* qrow = query + b * s.query_stride[0] + q * s.query_stride[1];
        QI32Vec wide_q[kChunks];
        for (int c = 0; c < kChunks; ++c) {
          wide_q[c] = q_vec_multiply(q_vec_load(qrow + c * kQLanes), plan_q);
        }
        for (int64_t e = 0; e < keys; ++e) {
          const TK* k0 = detail::q_gatv2_row(ops.key[0], b, q, e);
          const TK* k1 = ops.key_count > 1 ? detail::q_gatv2_row(ops.key[1], b, q, e) : kKeyZeros;
          bad += (k0 == nullptr ? 1 : 0) + (k1 == nullptr ? 1 : 0);
          k0 = k0 != nullptr ? k0 : kKeyZeros;
          k1 = k1 != nullptr ? k1 : kKeyZeros;
          QI32Vec acc[H] = {};
          for (int c = 0; c < kChunks; ++c) {
            // The sum fits int32 (checked above); M(0) = 0 for an absent k1.
            QI32Vec w = wide_q[c] + q_vec_multiply(q_vec_load(k0 + c * kQLanes), plan_k0);
            if (ops.key_count > 1) w += q_vec_multiply(q_vec_load(k1 + c * kQLanes), plan_k1);
            w = w < 0 ? q_vec_multiply(w, plan_alpha) : w;
            const QI32Vec z = q_vec_saturate<int16_t>(q_vec_rounding_shift_by<8>(w));
            for (int h = 0; h < H; ++h) acc[h] += z * weight[h][c];  // |z W| <= 2^22
          }
          for (int h = 0; h < H; ++h) {
            int64_t score = multiply_by_quantized_multiplier(q_vec_sum(acc[h]), p.score_requant[h]);
            if (bias != nullptr) {
              score += bias[b * s.bias_stride[0] + q * s.bias_stride[1] + e * s.bias_stride[2] +
                            h * s.bias_stride[3]];
            }
            weights[h][e] = saturate_symmetric<int16_t>(score);
          }
          keep[e] = mask == nullptr ||
                    mask[b * s.mask_stride[0] + q * s.mask_stride[1] + e * s.mask_stride[2]] != 0;
        }
        for (int h = 0; h < H; ++h) {
          q_softmax_row(keys, weights[h], 1, keep, 1, p.softmax, weights[h], 1);
        }
        // Value sums; an absent or out-of-range value row adds zeros (skipped).
        QI32Vec u[2][kChunks] = {};
        for (int v = 0; v < ops.value_count && v < 2; ++v) {
          for (int64_t e = 0; e < keys; ++e) {
            const TV* row = detail::q_gatv2_row(ops.value[v], b, q, e);
            if (row == nullptr) continue;
            for (int c = 0; c < kChunks; ++c) {
              QI32Vec a;
              if constexpr (kHeadDim % kQLanes == 0) {
                a = q_vec_splat(weights[c * kQLanes / kHeadDim][e]);
              } else {
                for (int i = 0; i < kQLanes; ++i) a[i] = weights[(c * kQLanes + i) / kHeadDim][e];
              }
              u[v][c] += a * q_vec_load(row + c * kQLanes);  // exact: kQGatv2MaxKeys
            }
          }
        }
        TO* o = out + (b * s.queries + q) * D;
        for (int c = 0; c < kChunks; ++c) {
          const QI32Vec w = q_vec_add_saturated(q_vec_multiply(u[0][c], plan_v0),
                                                q_vec_multiply(u[1][c], plan_v1));
          q_vec_store(o + c * kQLanes, q_vec_saturate<TO>(q_vec_rounding_shift_by<8>(w)));
        }
      }
    }
    return bad;
  }
}

}  // namespace i2x::kernels
