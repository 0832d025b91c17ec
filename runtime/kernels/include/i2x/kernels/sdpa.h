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
  int64_t batch = 1;    // batch x heads, the leading dim of q, kT, v and out
  int64_t queries = 1;  // rows of q and out
  int64_t keys = 1;     // columns of kT, rows of v
  int64_t key_dim = 1;  // columns of q, rows of kT
  int64_t value_dim = 1;
  float scale = 1.0f;                  // multiplies the dot products (after them, as the graph)
  int64_t bias_stride[3] = {0, 0, 0};  // b, q, e of the additive bias
};

// The most keys the fused kernel scores (its block of scores is on the stack).
constexpr int64_t kSdpaMaxKeys = 512;
constexpr int kSdpaQueryBlock = 4;

// q: [batch, queries, key_dim]; kt: [batch, key_dim, keys] (the keys
// transposed, as the graph's MatMul reads them); v: [batch, keys,
// value_dim]; bias: null or strided per (b, q, e); out: [batch, queries,
// value_dim]. All contiguous row-major.
inline void sdpa_attention_f32(const SdpaShape& s, const float* q, const float* kt, const float* v,
                               const float* bias, float* out) {
  using simd::F32Vec;
  constexpr int kLanes = simd::kF32Lanes;
  constexpr int64_t kPadded = (kSdpaMaxKeys + kLanes - 1) / kLanes * kLanes;
  constexpr int kBlock = kSdpaQueryBlock;
  alignas(64) float scores[kBlock][kPadded];
  const int64_t keys = s.keys < kSdpaMaxKeys ? s.keys : kSdpaMaxKeys;
  const int64_t padded = (keys + kLanes - 1) / kLanes * kLanes;
  const int64_t whole = keys / kLanes * kLanes;
  for (int64_t b = 0; b < s.batch; ++b) {
    const float* kb = kt + b * s.key_dim * s.keys;
    const float* vb = v + b * s.keys * s.value_dim;
    for (int64_t q0 = 0; q0 < s.queries; q0 += kBlock) {
      const int rows = static_cast<int>(s.queries - q0 < kBlock ? s.queries - q0 : kBlock);
      for (int r = 0; r < kBlock; ++r) {
        float* sr = scores[r];
        for (int64_t e = 0; e < padded; ++e) sr[e] = r < rows && e < keys ? 0.0f : -INFINITY;
        if (r >= rows) sr[0] = 0.0f;  // a block's unused rows stay finite
      }
      for (int r = 0; r < rows; ++r) {
        const float* qr = q + (b * s.queries + q0 + r) * s.key_dim;
        float* sr = scores[r];
        for (int64_t d = 0; d < s.key_dim; ++d) {
          const F32Vec qd = simd::splat(qr[d]);
          const float* kr = kb + d * s.keys;
          for (int64_t e = 0; e < whole; e += kLanes) {
            simd::store(sr + e, simd::load(sr + e) + qd * simd::load(kr + e));
          }
          for (int64_t e = whole; e < keys; ++e) sr[e] += qr[d] * kr[e];
        }
        for (int64_t e = 0; e < keys; ++e) {
          sr[e] *= s.scale;
          if (bias != nullptr) {
            sr[e] +=
                bias[b * s.bias_stride[0] + (q0 + r) * s.bias_stride[1] + e * s.bias_stride[2]];
          }
        }
      }
      float inv[kBlock];
      detail::gatv2_softmax(scores, keys, inv);
      for (int r = 0; r < rows; ++r) {
        float* o = out + (b * s.queries + q0 + r) * s.value_dim;
        for (int64_t j = 0; j < s.value_dim; ++j) o[j] = 0.0f;
        for (int64_t e = 0; e < keys; ++e) {
          const float p = scores[r][e];
          const float* vr = vb + e * s.value_dim;
          for (int64_t j = 0; j < s.value_dim; ++j) o[j] += p * vr[j];
        }
        for (int64_t j = 0; j < s.value_dim; ++j) o[j] *= inv[r];
      }
    }
  }
}

}  // namespace i2x::kernels
