// The fused multi-head GATv2 attention in integers, the scalar reference of
// the fixed-point path, with gatv2.h's interface (row sources by (b, q, e)
// strides and an optional untrusted gather index; the mask and an optional
// additive bias by strides). For every query row q (D values, scale s_q) and
// each of its keys e:
//   w_d  = M_q(q_d) + M_k0(k0_d) + M_k1(k1_d)   int32, scale s_z / 256
//   w_d  = w_d < 0 ? M_alpha(w_d) : w_d          LeakyReLU on the wide sum
//   z_d  = saturate16(rounding_divide_by_pot(w_d, 8))          int16, scale s_z
//   s_h  = saturate16(M_score[h](sum_d z_d W[d, h]) + bias)    int16, scale s_score
// (W int8 [D, H], one scale per head); then per head the masked softmax over
// the keys (q_softmax_row: int16 weights a, scale 1 / 32767), and per d:
//   u_d  = sum_e a[h(d), e] v0[e, d], likewise u'_d for v1   int32, exact
//   out_d = saturate(rounding_divide_by_pot(M_v0(u_d) + M_v1(u'_d), 8))
// M_* = multiply_by_quantized_multiplier (double rounding, ties up); the
// three- and two-term sums are exact in int64 and saturated to int32. Every
// sum is exact, so any order (SIMD, blocking) gives the same bits.
//
// As the float kernel: an out-of-range key index reads a zero row and is
// counted (the return value), an out-of-range value index reads zeros; keys
// beyond kQGatv2MaxKeys are not read; no keys gives zeros; a query whose keys
// are all masked weighs them uniformly.
#pragma once

#include <cstdint>

#include "i2x/kernels/gather.h"
#include "i2x/kernels/q_fixedpoint.h"
#include "i2x/kernels/q_softmax.h"

namespace i2x::kernels {

template <class T>
struct QGatv2Rows {
  const T* data = nullptr;
  const int64_t* index = nullptr;  // null: no gather
  int64_t index_extent = 0;        // rows the index selects among
  int64_t index_step = 0;          // elements between two selectable rows
  int64_t stride[3] = {0, 0, 0};   // elements per step of b, q, e
  int64_t index_stride[3] = {0, 0, 0};
  // Optional, key sources only: M_k(data[i]) for every element i of the source, made once per
  // call by q_gatv2_widen_keys_vec where a row is read for many (query, key) pairs (the spatial
  // attention's neighbour rows per mode). The reference ignores it; the vec kernel reads it.
  const int32_t* wide = nullptr;
};

template <class TK, class TV>
struct QGatv2Operands {
  QGatv2Rows<TK> key[2];
  int key_count = 1;
  QGatv2Rows<TV> value[2];
  int value_count = 1;
};

struct QGatv2Shape {
  int64_t batch = 1;
  int64_t queries = 1;
  int64_t keys = 1;
  int64_t query_stride[2] = {0, 0};       // b, q (each query row is D contiguous values)
  int64_t mask_stride[3] = {0, 0, 0};     // b, q, e of the mask (nonzero keeps a key)
  int64_t bias_stride[4] = {0, 0, 0, 0};  // b, q, e, h of the additive score bias
};

struct QGatv2Params {
  QuantizedMultiplier query_to_wide;         // s_q * 256 / s_z
  QuantizedMultiplier key_to_wide[2];        // s_k[i] * 256 / s_z
  QuantizedMultiplier alpha;                 // the LeakyReLU slope
  const QuantizedMultiplier* score_requant;  // [H]: s_z * s_w[h] / s_score
  QSoftmax softmax;                          // q_softmax_params(s_score)
  QuantizedMultiplier value_to_wide[2];      // s_v[i] * 256 / (32767 * s_out)
};

// The most keys per query (the scores live on the stack); with it the value
// sums stay exact in int32: sum_e a <= 32767 + keys, |v| <= 32768, so
// |u| <= 32895 * 32768 < 2^31.
inline constexpr int64_t kQGatv2MaxKeys = 128;

namespace detail {

// The row of source `r` for (b, q, e), or null when its gather index is out of range.
template <class T>
const T* q_gatv2_row(const QGatv2Rows<T>& r, int64_t b, int64_t q, int64_t e) {
  int64_t offset = b * r.stride[0] + q * r.stride[1] + e * r.stride[2];
  if (r.index != nullptr) {
    int64_t i = 0;
    if (!normalize_index(
            r.index[b * r.index_stride[0] + q * r.index_stride[1] + e * r.index_stride[2]],
            r.index_extent, &i)) {
      return nullptr;
    }
    offset += i * r.index_step;
  }
  return r.data + offset;
}

inline int32_t q_sum_saturated(int32_t a, int32_t b, int32_t c = 0) {
  return saturate_symmetric<int32_t>(int64_t{a} + b + c);
}

}  // namespace detail

// query: rows of D values (scale s_q); score_weight: int8 [D, H]; mask: null
// (all kept) or uint8 by s.mask_stride; bias: null or int16 in the scores'
// scale by s.bias_stride; out: [batch, queries, D] (heads concatenated),
// scale s_out. Returns the out-of-range key indices met.
template <int D, int H, class TQ, class TK, class TV, class TO>
int64_t q_gatv2_attention(const QGatv2Shape& s, const TQ* query, const QGatv2Operands<TK, TV>& ops,
                          const int8_t* score_weight, const uint8_t* mask, const int16_t* bias,
                          const QGatv2Params& p, TO* out) {
  static_assert(D % H == 0, "the heads split D evenly");
  static_assert(int64_t{D} * 32768 * 128 <= 2147483647, "the score sums stay exact in int32");
  constexpr int kHeadDim = D / H;
  static constexpr TK kKeyZeros[D] = {};
  static constexpr TV kValueZeros[D] = {};
  const int64_t keys = s.keys < kQGatv2MaxKeys ? s.keys : kQGatv2MaxKeys;
  if (keys <= 0) {
    for (int64_t i = 0; i < s.batch * s.queries * D; ++i) out[i] = TO{0};
    return 0;
  }
  int64_t bad = 0;
  int16_t weights[H][kQGatv2MaxKeys];
  uint8_t keep[kQGatv2MaxKeys];
  for (int64_t b = 0; b < s.batch; ++b) {
    for (int64_t q = 0; q < s.queries; ++q) {
      const TQ* qrow = query + b * s.query_stride[0] + q * s.query_stride[1];
      for (int64_t e = 0; e < keys; ++e) {
        const TK* k0 = detail::q_gatv2_row(ops.key[0], b, q, e);
        const TK* k1 = ops.key_count > 1 ? detail::q_gatv2_row(ops.key[1], b, q, e) : kKeyZeros;
        bad += (k0 == nullptr ? 1 : 0) + (k1 == nullptr ? 1 : 0);
        k0 = k0 != nullptr ? k0 : kKeyZeros;
        k1 = k1 != nullptr ? k1 : kKeyZeros;
        int16_t z[D];
        for (int d = 0; d < D; ++d) {
          int32_t w =
              detail::q_sum_saturated(multiply_by_quantized_multiplier(qrow[d], p.query_to_wide),
                                      multiply_by_quantized_multiplier(k0[d], p.key_to_wide[0]),
                                      multiply_by_quantized_multiplier(k1[d], p.key_to_wide[1]));
          if (w < 0) w = multiply_by_quantized_multiplier(w, p.alpha);
          z[d] = saturate_symmetric<int16_t>(rounding_divide_by_pot(w, 8));
        }
        for (int h = 0; h < H; ++h) {
          int32_t acc = 0;  // |acc| <= D * 2^15 * 2^7 < 2^31
          for (int d = 0; d < D; ++d) acc += int32_t{z[d]} * score_weight[d * H + h];
          int64_t score = multiply_by_quantized_multiplier(acc, p.score_requant[h]);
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
      int32_t u[2][D] = {};
      for (int64_t e = 0; e < keys; ++e) {
        for (int v = 0; v < 2; ++v) {
          const TV* row =
              v < ops.value_count ? detail::q_gatv2_row(ops.value[v], b, q, e) : nullptr;
          row = row != nullptr ? row : kValueZeros;
          for (int d = 0; d < D; ++d) u[v][d] += int32_t{weights[d / kHeadDim][e]} * row[d];
        }
      }
      TO* o = out + (b * s.queries + q) * D;
      for (int d = 0; d < D; ++d) {
        const int32_t w =
            detail::q_sum_saturated(multiply_by_quantized_multiplier(u[0][d], p.value_to_wide[0]),
                                    multiply_by_quantized_multiplier(u[1][d], p.value_to_wide[1]));
        o[d] = saturate_symmetric<TO>(rounding_divide_by_pot(w, 8));
      }
    }
  }
  return bad;
}

}  // namespace i2x::kernels
