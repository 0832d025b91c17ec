// Fused scaled dot-product attention as PyTorch exports it
// (torch.nn.MultiheadAttention, TransformerEncoderLayer):
//   s = MatMul(q, kT) [* scale] [+ bias]; a = Softmax(s, -1); out = MatMul(a, v)
// one block of kSdpaQueryBlock queries at a time, so the [batch, queries,
// keys] score tensor is never materialised beyond one block (on the stack).
// Its arithmetic differs from the unfused ops only in sum order and exp: the
// score dot products sum over the key dimension in order, the softmax is
// GATv2's (Cephes exp, relative error about 2e-7; max and sum by vectors),
// and 1 / sum is applied to the weighted sum of the values (exp(s) v / sum).
// The kernel test bounds the difference to the unfused ops (1e-5).
#pragma once

#include <cmath>
#include <cstdint>

#include "i2x/kernels/gatv2.h"
#include "i2x/kernels/simd.h"

namespace i2x::kernels {

struct SdpaShape {
  int64_t batch = 1;                   // batch x heads, the leading dim of q, kT, v and out
  int64_t queries = 1;                 // rows of q and out
  int64_t keys = 1;                    // columns of kT, rows of v
  float scale = 1.0f;                  // multiplies the dot products (after them, as the graph)
  int64_t bias_stride[3] = {0, 0, 0};  // b, q, e of the additive bias
};

// The most keys the fused kernel scores (its block of scores is on the stack).
constexpr int64_t kSdpaMaxKeys = 512;
constexpr int kSdpaQueryBlock = 4;

namespace detail {

// scores[r][e] = sum over d, in order, of q[r][d] kT[d][e], for `rows` query
// rows at once: each vector of keys is loaded once for all rows and summed
// in registers.
template <int Dk, int kBlock, int64_t Capacity>
inline void sdpa_scores(const float* q, const float* kt, int64_t keys, int rows,
                        float (&scores)[kBlock][Capacity]) {
  (void)rows;
  using simd::F32Vec;
  constexpr int kLanes = simd::kF32Lanes;
  const int64_t whole = keys / kLanes * kLanes;
  for (int64_t e = 0; e < whole; e += kLanes) {
    F32Vec acc[kBlock] = {};
    for (int d = 0; d < Dk; ++d) {
      const F32Vec k = simd::load(kt + d * keys + e);
      for (int r = 0; r < kBlock; ++r) acc[r] += simd::splat(q[r * Dk + d]) * k;
    }
    for (int r = 0; r < kBlock; ++r) simd::store(scores[r] + e, acc[r]);
  }
  for (int r = 0; r < kBlock; ++r) {  // every row: the unused ones score zeros
    for (int64_t e = whole; e < keys; ++e) {
      float acc = 0.0f;
      for (int d = 0; d < Dk; ++d) acc += q[r * Dk + d] * kt[d * keys + e];
      scores[r][e] = acc;
    }
  }
}

// out[r] = inv[r] * sum over e, in order, of weights[r][e] v[e], all rows at once.
template <int Dv, int kBlock, int64_t Capacity>
inline void sdpa_values(const float (&weights)[kBlock][Capacity], const float* v, int64_t keys,
                        const float (&inv)[kBlock], int rows, float* out) {
  using simd::F32Vec;
  constexpr int kLanes = simd::kF32Lanes;
  if constexpr (Dv % kLanes == 0) {
    constexpr int kChunks = Dv / kLanes;
    F32Vec acc[kBlock][kChunks] = {};
    for (int64_t e = 0; e < keys; ++e) {
      for (int c = 0; c < kChunks; ++c) {
        const F32Vec x = simd::load(v + e * Dv + c * kLanes);
        for (int r = 0; r < kBlock; ++r) acc[r][c] += simd::splat(weights[r][e]) * x;
      }
    }
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < kChunks; ++c) simd::store(out + r * Dv + c * kLanes, acc[r][c] * inv[r]);
    }
  } else {
    for (int r = 0; r < rows; ++r) {
      float acc[Dv] = {};
      for (int64_t e = 0; e < keys; ++e) {
        for (int j = 0; j < Dv; ++j) acc[j] += weights[r][e] * v[e * Dv + j];
      }
      for (int j = 0; j < Dv; ++j) out[r * Dv + j] = acc[j] * inv[r];
    }
  }
}

}  // namespace detail

// q: [batch, queries, Dk]; kt: [batch, Dk, keys] (the keys transposed, as
// the graph's MatMul reads them); v: [batch, keys, Dv]; bias: null or
// strided per (b, q, e); out: [batch, queries, Dv]. All contiguous
// row-major. Keys beyond kSdpaMaxKeys are not read (the generator fuses
// only up to it).
template <int Dk, int Dv>
void sdpa_attention_f32(const SdpaShape& s, const float* q, const float* kt, const float* v,
                        const float* bias, float* out) {
  constexpr int kLanes = simd::kF32Lanes;
  constexpr int64_t kPadded = (kSdpaMaxKeys + kLanes - 1) / kLanes * kLanes;
  constexpr int kBlock = kSdpaQueryBlock;
  alignas(64) float scores[kBlock][kPadded];
  alignas(64) float block_q[kBlock * Dk];
  const int64_t keys = s.keys < kSdpaMaxKeys ? s.keys : kSdpaMaxKeys;
  const int64_t padded = (keys + kLanes - 1) / kLanes * kLanes;
  for (int64_t b = 0; b < s.batch; ++b) {
    const float* kb = kt + b * Dk * s.keys;
    const float* vb = v + b * s.keys * Dv;
    for (int64_t q0 = 0; q0 < s.queries; q0 += kBlock) {
      const int rows = static_cast<int>(s.queries - q0 < kBlock ? s.queries - q0 : kBlock);
      // A block's unused rows score zeros (finite, never stored).
      for (int i = 0; i < kBlock * Dk; ++i) {
        block_q[i] = i < rows * Dk ? q[(b * s.queries + q0) * Dk + i] : 0.0f;
      }
      detail::sdpa_scores<Dk>(block_q, kb, keys, rows, scores);
      for (int r = 0; r < kBlock; ++r) {
        float* sr = scores[r];
        for (int64_t e = 0; e < keys; ++e) {
          sr[e] *= s.scale;
          if (bias != nullptr && r < rows) {
            sr[e] +=
                bias[b * s.bias_stride[0] + (q0 + r) * s.bias_stride[1] + e * s.bias_stride[2]];
          }
        }
        for (int64_t e = keys; e < padded; ++e) sr[e] = -INFINITY;
      }
      float inv[kBlock];
      detail::gatv2_softmax(scores, keys, inv);
      detail::sdpa_values<Dv>(scores, vb, keys, inv, rows, out + (b * s.queries + q0) * Dv);
    }
  }
}

}  // namespace i2x::kernels
