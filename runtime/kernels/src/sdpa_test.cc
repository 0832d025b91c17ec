// The fused dot-product attention kernel against the unfused graph's
// arithmetic (MatMul, scale, bias, the Softmax kernel, MatMul) with the whole
// [B, Q, E] score tensor materialised.
#include "i2x/kernels/sdpa.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "i2x/kernels/softmax.h"

namespace i2x::kernels {
namespace {

std::vector<float> random_floats(size_t n, std::mt19937* rng, float scale = 1.0f) {
  std::uniform_real_distribution<float> u(-scale, scale);
  std::vector<float> v(n);
  for (float& x : v) x = u(*rng);
  return v;
}

struct Dims {
  int64_t key_dim, value_dim;
};

std::vector<float> unfused(const SdpaShape& s, Dims dims, const std::vector<float>& q,
                           const std::vector<float>& kt, const std::vector<float>& v,
                           const float* bias) {
  std::vector<float> scores(static_cast<size_t>(s.batch * s.queries * s.keys));
  for (int64_t b = 0; b < s.batch; ++b) {
    for (int64_t i = 0; i < s.queries; ++i) {
      for (int64_t e = 0; e < s.keys; ++e) {
        float acc = 0.0f;
        for (int64_t d = 0; d < dims.key_dim; ++d) {
          acc += q[static_cast<size_t>((b * s.queries + i) * dims.key_dim + d)] *
                 kt[static_cast<size_t>((b * dims.key_dim + d) * s.keys + e)];
        }
        acc *= s.scale;
        if (bias != nullptr)
          acc += bias[b * s.bias_stride[0] + i * s.bias_stride[1] + e * s.bias_stride[2]];
        scores[static_cast<size_t>((b * s.queries + i) * s.keys + e)] = acc;
      }
    }
  }
  std::vector<float> weights(scores.size());
  softmax<float>(s.batch * s.queries, s.keys, 1, scores.data(), weights.data());
  std::vector<float> out(static_cast<size_t>(s.batch * s.queries * dims.value_dim), 0.0f);
  for (int64_t b = 0; b < s.batch; ++b) {
    for (int64_t i = 0; i < s.queries; ++i) {
      for (int64_t j = 0; j < dims.value_dim; ++j) {
        float acc = 0.0f;
        for (int64_t e = 0; e < s.keys; ++e) {
          acc += weights[static_cast<size_t>((b * s.queries + i) * s.keys + e)] *
                 v[static_cast<size_t>((b * s.keys + e) * dims.value_dim + j)];
        }
        out[static_cast<size_t>((b * s.queries + i) * dims.value_dim + j)] = acc;
      }
    }
  }
  return out;
}

float max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  float worst = 0.0f;
  for (size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::fabs(a[i] - b[i]));
  return worst;
}

template <int Dk, int Dv>
void check(const SdpaShape& s, bool masked) {
  const Dims dims{Dk, Dv};
  std::mt19937 rng(14);
  const auto q = random_floats(static_cast<size_t>(s.batch * s.queries * dims.key_dim), &rng, 2.0f);
  const auto kt = random_floats(static_cast<size_t>(s.batch * dims.key_dim * s.keys), &rng, 2.0f);
  const auto v = random_floats(static_cast<size_t>(s.batch * s.keys * dims.value_dim), &rng);
  // A key padding mask per (b, e): the last keys of each batch masked out.
  std::vector<float> bias(static_cast<size_t>(s.batch * s.keys), 0.0f);
  for (int64_t b = 0; b < s.batch; ++b) {
    for (int64_t e = s.keys - 1 - b; e < s.keys; ++e)
      bias[static_cast<size_t>(b * s.keys + e)] = -INFINITY;
  }
  const float* bp = masked ? bias.data() : nullptr;
  std::vector<float> got(static_cast<size_t>(s.batch * s.queries * dims.value_dim), NAN);
  sdpa_attention_f32<Dk, Dv>(s, q.data(), kt.data(), v.data(), bp, got.data());
  EXPECT_LE(max_abs_diff(got, unfused(s, dims, q, kt, v, bp)), 1e-5f);
}

TEST(SdpaAttention, MatchesTheUnfusedOpsOnRaggedBlocksAndKeys) {
  // 7 queries: a partial block; 37 keys: a partial vector.
  SdpaShape s{.batch = 3, .queries = 7, .keys = 37, .scale = 0.25f};
  s.bias_stride[0] = 37;
  s.bias_stride[2] = 1;
  check<16, 8>(s, true);
  check<5, 3>(s, true);  // head dims of no whole vector
}

TEST(SdpaAttention, MatchesTheUnfusedOpsWithoutMask) {
  check<16, 16>(SdpaShape{.batch = 4, .queries = 64, .keys = 64, .scale = 1.0f}, false);
}

TEST(SdpaAttention, OneKey) {
  check<3, 5>(SdpaShape{.batch = 1, .queries = 5, .keys = 1, .scale = 0.5f}, false);
}

}  // namespace
}  // namespace i2x::kernels
