// Fused multi-head GATv2 attention: for every query, gather its keys (with an
// optional edge term), score them with LeakyReLU and the score projection, add
// the mask bias, softmax over the keys and sum the values, without ever
// materialising the [batch, queries, keys, D] intermediates the unfused graph
// builds. The generator emits it where it recognises the exporter's pattern
//   z = LeakyRelu(q + (k1 + k2)); s = z W + bias; a = Softmax(s, keys)
//   out = ReduceSum(a[..., None] * reshape(v1 + v2, [..., H, D/H]), keys)
// and reproduces that arithmetic in the same order per element, except for
// the score dot products (any GEMM sums in its own order).
//
// Key and value rows come from "row sources": a row-major tensor of D-float
// rows addressed by (b, q, e) strides, optionally through a gather index (the
// neighbour table, an untrusted model input: an index out of range reads a
// zero row and is counted, as the Gather kernel does).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

#include "i2x/kernels/gather.h"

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

// exp(x) for the softmax, written so the compiler vectorises a loop of it
// (std::exp is a scalar call): Cephes' expf polynomial after a range
// reduction by round-to-nearest through the 1.5 * 2^23 trick. Relative error
// about 2e-7 on [-87, 88]; below -87 (a masked key) it returns exp(-87),
// about 1.6e-38, where the reference has 0.
inline float gatv2_exp(float x) {
  x = x < -87.0f ? -87.0f : (x > 88.0f ? 88.0f : x);
  constexpr float kRound = 12582912.0f;  // 1.5 * 2^23
  const float n = (x * 1.44269504088896341f + kRound) - kRound;
  float r = x - n * 0.693359375f;
  r = r - n * -2.12194440e-4f;
  float p = 1.9875691500E-4f;
  p = p * r + 1.3981999507E-3f;
  p = p * r + 8.3334519073E-3f;
  p = p * r + 4.1665795894E-2f;
  p = p * r + 1.6666665459E-1f;
  p = p * r + 5.0000001201E-1f;
  p = p * r * r + r + 1.0f;
  const int32_t bits = (static_cast<int32_t>(n) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return p * scale;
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

}  // namespace detail

// query: rows of D floats; score_weight: [D, H] as in the graph's MatMul;
// bias: null or strided per (b, q, e, h); out: [batch, queries, D] (heads
// concatenated). Returns the number of out-of-range gather indices met
// (counted once per key row and query row that reads it).
//
// The loops are written so the compiler vectorises them without reassociating
// anything it must not: every inner loop is elementwise over 16 lanes, the
// score dot products keep 16 partial sums (summed in a fixed order), and a
// missing second source or an out-of-range row reads a row of zeros (x + 0
// is x), so there are no branches in the inner loops.
template <int D, int H>
int64_t gatv2_attention_f32(const Gatv2Shape& s, const float* query, const Gatv2Operands& ops,
                            const float* score_weight, const float* bias, float* out) {
  static_assert(D % H == 0, "the heads split D evenly");
  constexpr int kHeadDim = D / H;
  constexpr int kLanes = 16;
  static_assert(D % kLanes == 0, "D is a multiple of 16");
  alignas(64) static constexpr float kZeros[D] = {};
  alignas(64) float weight_t[H][D];  // score weight per head, contiguous over D
  for (int d = 0; d < D; ++d) {
    for (int h = 0; h < H; ++h) weight_t[h][d] = score_weight[d * H + h];
  }
  int64_t bad = 0;
  alignas(64) float scores[H][kGatv2MaxKeys];
  alignas(64) float z[D];
  const int64_t keys = s.keys < kGatv2MaxKeys ? s.keys : kGatv2MaxKeys;
  const float alpha = s.alpha;
  auto row_or_zeros = [&](const Gatv2Rows& r, int64_t b, int64_t q, int64_t e) {
    const float* row = detail::gatv2_row(r, b, q, e);
    bad += row == nullptr ? 1 : 0;
    return row != nullptr ? row : kZeros;
  };
  for (int64_t b = 0; b < s.batch; ++b) {
    for (int64_t q = 0; q < s.queries; ++q) {
      const float* qrow = query + b * s.query_stride[0] + q * s.query_stride[1];
      for (int64_t e = 0; e < keys; ++e) {
        const float* k0 = row_or_zeros(ops.key[0], b, q, e);
        const float* k1 = ops.key_count > 1 ? row_or_zeros(ops.key[1], b, q, e) : kZeros;
        for (int d = 0; d < D; ++d) {
          const float x = qrow[d] + (k0[d] + k1[d]);
          const float y = x * alpha;
          z[d] = x >= 0.0f ? x : y;
        }
        // 16 partial sums per head, then a fixed pairwise tree.
        alignas(64) float part[H][kLanes] = {};
        for (int h = 0; h < H; ++h) {
          for (int d = 0; d < D; d += kLanes) {
            for (int j = 0; j < kLanes; ++j) part[h][j] += z[d + j] * weight_t[h][d + j];
          }
        }
        for (int width = kLanes / 2; width >= 1; width /= 2) {
          for (int h = 0; h < H; ++h) {
            for (int j = 0; j < width; ++j) part[h][j] += part[h][j + width];
          }
        }
        for (int h = 0; h < H; ++h) {
          scores[h][e] = bias == nullptr
                             ? part[h][0]
                             : part[h][0] + bias[b * s.bias_stride[0] + q * s.bias_stride[1] +
                                                 e * s.bias_stride[2] + h * s.bias_stride[3]];
        }
      }
      for (int h = 0; h < H; ++h) {
        float* sh = scores[h];
        float max = sh[0];
        for (int64_t e = 1; e < keys; ++e) max = sh[e] > max ? sh[e] : max;
        for (int64_t e = 0; e < keys; ++e) sh[e] = detail::gatv2_exp(sh[e] - max);
        float sum = 0.0f;
        for (int64_t e = 0; e < keys; ++e) sum += sh[e];
        const float scale = 1.0f / sum;
        for (int64_t e = 0; e < keys; ++e) sh[e] *= scale;
      }
      alignas(64) float acc[D] = {};
      for (int64_t e = 0; e < keys; ++e) {
        const float* v0 = detail::gatv2_row(ops.value[0], b, q, e);
        const float* v1 = ops.value_count > 1 ? detail::gatv2_row(ops.value[1], b, q, e) : kZeros;
        v0 = v0 != nullptr ? v0 : kZeros;
        v1 = v1 != nullptr ? v1 : kZeros;
        for (int h = 0; h < H; ++h) {
          const float a = scores[h][e];
          for (int j = 0; j < kHeadDim; ++j) {
            const int d = h * kHeadDim + j;
            acc[d] += a * (v0[d] + v1[d]);
          }
        }
      }
      float* o = out + (b * s.queries + q) * D;
      for (int d = 0; d < D; ++d) o[d] = acc[d];
    }
  }
  return bad;
}

}  // namespace i2x::kernels
