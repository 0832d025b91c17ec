// Fused multi-head GATv2 attention: for every query, gather its keys (with an
// optional edge term), score them with LeakyReLU and the score projection, add
// the mask bias, softmax over the keys and sum the values, without ever
// materialising the [batch, queries, keys, D] intermediates the unfused graph
// builds. The generator emits it where it recognises the exporter's pattern
//   z = LeakyRelu(q + (k1 + k2)); s = z W + bias; a = Softmax(s, keys)
//   out = ReduceSum(a[..., None] * reshape(v1 + v2, [..., H, D/H]), keys)
// and reproduces that arithmetic elementwise, with three sums in their own
// order: the score dot products (as any GEMM), the softmax's denominator (by
// vectors, then halving), and the weights' 1 / sum, applied to the weighted
// sum of the values instead of to each weight (exp(s) v / sum, not
// (exp(s) / sum) v). The kernel test bounds the difference (1e-5).
//
// Key and value rows come from "row sources": a row-major tensor of D-float
// rows addressed by (b, q, e) strides, optionally through a gather index (the
// neighbour table, an untrusted model input: an index out of range reads a
// zero row and is counted, as the Gather kernel does).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>

#include "i2x/kernels/gather.h"
#include "i2x/kernels/simd.h"

namespace i2x::kernels {

struct Gatv2Rows {
  const float* data = nullptr;
  const int64_t* index = nullptr;  // null: no gather
  int64_t index_extent = 0;        // rows the index selects among
  int64_t index_step = 0;          // elements between two selectable rows
  int64_t stride[3] = {0, 0, 0};   // elements per step of b, q, e
  int64_t index_stride[3] = {0, 0, 0};
};

struct Gatv2Operands {
  Gatv2Rows key[2];
  int key_count = 1;
  Gatv2Rows value[2];
  int value_count = 1;
};

struct Gatv2Shape {
  int64_t batch = 1;
  int64_t queries = 1;
  int64_t keys = 1;
  int64_t query_stride[2] = {0, 0};       // b, q (each query row is D contiguous floats)
  int64_t bias_stride[4] = {0, 0, 0, 0};  // b, q, e, h of the additive score bias
  float alpha = 0.2f;                     // LeakyReLU slope
};

// The most keys per query the fused kernel scores (its scratch is on the stack).
constexpr int64_t kGatv2MaxKeys = 128;

namespace detail {

inline float exponent_scale(float n) {
  const int32_t bits = (static_cast<int32_t>(n) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return scale;
}

inline simd::F32Vec exponent_scale(simd::F32Vec n) {
  const simd::I32Vec bits = (__builtin_convertvector(n, simd::I32Vec) + 127) << 23;
  simd::F32Vec scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return scale;
}

// exp(x) for the softmax, on a float or lanewise on a vector (std::exp is a
// scalar call): Cephes' expf polynomial after a range reduction by
// round-to-nearest through the 1.5 * 2^23 trick. Relative error about 2e-7
// on [-87, 88]; below -87 (a masked key) it returns exp(-87), about 1.6e-38,
// where the reference has 0. Float and vector give the same bits.
template <class V>
inline V gatv2_exp(V x) {
  const V lowest = V{} - 87.0f;  // a float, or every lane
  const V highest = V{} + 88.0f;
  x = x < lowest ? lowest : (x > highest ? highest : x);
  constexpr float kRound = 12582912.0f;  // 1.5 * 2^23
  const V n = (x * 1.44269504088896341f + kRound) - kRound;
  V r = x - n * 0.693359375f;
  r = r - n * -2.12194440e-4f;
  V p = V{} + 1.9875691500E-4f;
  p = p * r + 1.3981999507E-3f;
  p = p * r + 8.3334519073E-3f;
  p = p * r + 4.1665795894E-2f;
  p = p * r + 1.6666665459E-1f;
  p = p * r + 5.0000001201E-1f;
  p = p * r * r + r + 1.0f;
  return p * exponent_scale(n);
}

// The row of source `r` for (b, q, e), or null when its gather index is out of range.
inline const float* gatv2_row(const Gatv2Rows& r, int64_t b, int64_t q, int64_t e) {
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

// out[h] = op over the lanes of part[h], by halving (simd::reduce_each when
// the heads fit one vector).
template <class Op, int H>
inline void gatv2_reduce_heads(const simd::F32Vec (&part)[H], float (&out)[H]) {
  if constexpr (H <= simd::kF32Lanes && (H & (H - 1)) == 0) {
    const simd::F32Vec all = simd::reduce_each<H, Op>(part);
    for (int h = 0; h < H; ++h) out[h] = all[h];
  } else {
    for (int h = 0; h < H; ++h) {
      out[h] =
          std::is_same_v<Op, simd::Max> ? simd::reduce_max(part[h]) : simd::reduce_add(part[h]);
    }
  }
}

// The H score dot products of one key: z (D floats in D / kF32Lanes vectors)
// times each head's weight column. Each head sums lanewise over the vectors
// in order, then across lanes by halving.
template <int D, int H>
inline void gatv2_scores(const simd::F32Vec (&z)[D / simd::kF32Lanes],
                         const simd::F32Vec (&weight)[H][D / simd::kF32Lanes], float (&out)[H]) {
  constexpr int kChunks = D / simd::kF32Lanes;
  simd::F32Vec part[H];
  for (int h = 0; h < H; ++h) {
    part[h] = z[0] * weight[h][0];
    for (int c = 1; c < kChunks; ++c) part[h] += z[c] * weight[h][c];
  }
  gatv2_reduce_heads<simd::Add>(part, out);
}

// The softmax's numerators in place over scores[h][0, keys) for every head
// at once, rows padded with -inf up to a whole number of vectors (the
// padding becomes 0), and in scale[h] the reciprocal of each head's sum: the
// weights are scores * scale. The heads' max and sum are taken together
// (gatv2_reduce_heads); the sum by blocks of lanes, then by halving.
template <int H, int64_t Capacity>
inline void gatv2_softmax(float (&scores)[H][Capacity], int64_t keys, float (&scale)[H]) {
  using simd::F32Vec;
  using simd::I32Vec;
  constexpr int kLanes = simd::kF32Lanes;
  const int64_t padded = (keys + kLanes - 1) / kLanes * kLanes;
  F32Vec part[H];
  for (int h = 0; h < H; ++h) {
    part[h] = simd::load(scores[h]);
    for (int64_t e = kLanes; e < padded; e += kLanes) {
      part[h] = simd::max(part[h], simd::load(scores[h] + e));
    }
  }
  float max[H];
  gatv2_reduce_heads<simd::Max>(part, max);
  I32Vec lane{};
  for (int j = 0; j < kLanes; ++j) lane[j] = j;
  for (int h = 0; h < H; ++h) {
    part[h] = F32Vec{};
    for (int64_t e = 0; e < padded; e += kLanes) {
      const F32Vec x = gatv2_exp(simd::load(scores[h] + e) - max[h]);
      const F32Vec kept = lane < static_cast<int>(keys - e) ? x : F32Vec{};
      simd::store(scores[h] + e, kept);
      part[h] += kept;
    }
  }
  float sum[H];
  gatv2_reduce_heads<simd::Add>(part, sum);
  for (int h = 0; h < H; ++h) scale[h] = 1.0f / sum[h];
}

}  // namespace detail

// query: rows of D floats; score_weight: [D, H] as in the graph's MatMul;
// bias: null or strided per (b, q, e, h); out: [batch, queries, D] (heads
// concatenated). Returns the number of out-of-range gather indices met
// (counted once per key row and query row that reads it).
//
// Everything runs on whole vectors with no branch inside a key's work: a
// missing second source or an out-of-range row reads a row of zeros (x + 0
// is x). Beyond the score dot products, the softmax's max and sum are taken
// by halving (any order gives the same max; the sum differs from a
// sequential one only by rounding).
template <int D, int H>
int64_t gatv2_attention_f32(const Gatv2Shape& s, const float* query, const Gatv2Operands& ops,
                            const float* score_weight, const float* bias, float* out) {
  using simd::F32Vec;
  constexpr int kLanes = simd::kF32Lanes;
  static_assert(D % H == 0, "the heads split D evenly");
  static_assert(D % 16 == 0, "D is a multiple of 16");
  constexpr int kChunks = D / kLanes;
  constexpr int kHeadDim = D / H;
  // Every vector of a key row then belongs to one head.
  constexpr bool kWholeHeads = kHeadDim % kLanes == 0;
  alignas(64) static constexpr float kZeros[D] = {};
  F32Vec weight[H][kChunks];  // score weight per head, contiguous over D
  for (int h = 0; h < H; ++h) {
    for (int c = 0; c < kChunks; ++c) {
      alignas(64) float lanes[kLanes];
      for (int j = 0; j < kLanes; ++j) lanes[j] = score_weight[(c * kLanes + j) * H + h];
      weight[h][c] = simd::load(lanes);
    }
  }
  int64_t bad = 0;
  constexpr int64_t kPaddedKeys = (kGatv2MaxKeys + kLanes - 1) / kLanes * kLanes;
  alignas(64) float scores[H][kPaddedKeys];
  const int64_t keys = s.keys < kGatv2MaxKeys ? s.keys : kGatv2MaxKeys;
  const int64_t padded_keys = (keys + kLanes - 1) / kLanes * kLanes;
  const float alpha = s.alpha;
  if (keys == 0) {  // a sum over no keys, as ReduceSum over an empty axis: zeros
    for (int64_t i = 0; i < s.batch * s.queries * D; ++i) out[i] = 0.0f;
    return 0;
  }
  auto row_or_zeros = [&](const Gatv2Rows& r, int64_t b, int64_t q, int64_t e) {
    const float* row = detail::gatv2_row(r, b, q, e);
    bad += row == nullptr ? 1 : 0;
    return row != nullptr ? row : kZeros;
  };
  for (int64_t b = 0; b < s.batch; ++b) {
    for (int64_t q = 0; q < s.queries; ++q) {
      const float* qrow = query + b * s.query_stride[0] + q * s.query_stride[1];
      F32Vec qv[kChunks];
      for (int c = 0; c < kChunks; ++c) qv[c] = simd::load(qrow + c * kLanes);
      for (int h = 0; h < H; ++h) {
        for (int64_t e = keys; e < padded_keys; ++e) scores[h][e] = -INFINITY;
      }
      for (int64_t e = 0; e < keys; ++e) {
        const float* k0 = row_or_zeros(ops.key[0], b, q, e);
        const float* k1 = ops.key_count > 1 ? row_or_zeros(ops.key[1], b, q, e) : kZeros;
        F32Vec z[kChunks];
        for (int c = 0; c < kChunks; ++c) {
          const F32Vec k = simd::load(k0 + c * kLanes) + simd::load(k1 + c * kLanes);
          z[c] = simd::leaky_relu(qv[c] + k, alpha);
        }
        float score[H];
        detail::gatv2_scores<D, H>(z, weight, score);
        for (int h = 0; h < H; ++h) {
          scores[h][e] = bias == nullptr
                             ? score[h]
                             : score[h] + bias[b * s.bias_stride[0] + q * s.bias_stride[1] +
                                               e * s.bias_stride[2] + h * s.bias_stride[3]];
        }
      }
      float scale[H];
      detail::gatv2_softmax(scores, keys, scale);
      F32Vec acc[kChunks] = {};
      for (int64_t e = 0; e < keys; ++e) {
        const float* v0 = detail::gatv2_row(ops.value[0], b, q, e);
        const float* v1 = ops.value_count > 1 ? detail::gatv2_row(ops.value[1], b, q, e) : kZeros;
        v0 = v0 != nullptr ? v0 : kZeros;
        v1 = v1 != nullptr ? v1 : kZeros;
        for (int c = 0; c < kChunks; ++c) {
          F32Vec a;
          if constexpr (kWholeHeads) {
            a = simd::splat(scores[c * kLanes / kHeadDim][e]);
          } else {
            alignas(64) float lanes[kLanes];
            for (int j = 0; j < kLanes; ++j) lanes[j] = scores[(c * kLanes + j) / kHeadDim][e];
            a = simd::load(lanes);
          }
          acc[c] += a * (simd::load(v0 + c * kLanes) + simd::load(v1 + c * kLanes));
        }
      }
      float* o = out + (b * s.queries + q) * D;
      for (int c = 0; c < kChunks; ++c) {
        if constexpr (kWholeHeads) {
          acc[c] *= scale[c * kLanes / kHeadDim];
        } else {
          alignas(64) float lanes[kLanes];
          for (int j = 0; j < kLanes; ++j) lanes[j] = scale[(c * kLanes + j) / kHeadDim];
          acc[c] *= simd::load(lanes);
        }
        simd::store(o + c * kLanes, acc[c]);
      }
    }
  }
  return bad;
}

}  // namespace i2x::kernels
