// The fused GATv2 kernel against the unfused graph's arithmetic, step by step
// with every [B, Q, E, D] intermediate materialised, as the exporter's ONNX
// graph computes it.
#include "i2x/kernels/gatv2.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "i2x/kernels/softmax.h"

namespace i2x::kernels {
namespace {

std::vector<float> random_floats(size_t n, std::mt19937* rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> v(n);
  for (float& x : v) x = u(*rng);
  return v;
}

// The spatial attention of the model: B agents, Q modes; the keys of agent b
// in mode q are the projected mode rows src[index[b, e], q] plus an edge row
// edge[b, e] shared by all modes; mask[b, e] gives the bias (m - 1) * 1e9.
template <int D, int H, int E>
struct Case {
  static constexpr int kD = D;
  static constexpr int kH = H;
  int64_t b = 3, q = 2, e = E, rows = 5;
  std::vector<float> query, key_src, key_edge, value_src, value_edge, weight, mask, bias;
  std::vector<int64_t> index;

  explicit Case(std::mt19937* rng) {
    query = random_floats(static_cast<size_t>(b * q * kD), rng);
    key_src = random_floats(static_cast<size_t>(rows * q * kD), rng);
    value_src = random_floats(static_cast<size_t>(rows * q * kD), rng);
    key_edge = random_floats(static_cast<size_t>(b * e * kD), rng);
    value_edge = random_floats(static_cast<size_t>(b * e * kD), rng);
    weight = random_floats(static_cast<size_t>(kD * kH), rng);
    std::uniform_int_distribution<int64_t> pick(0, rows - 1);
    for (int64_t i = 0; i < b * e; ++i) {
      index.push_back(pick(*rng));
      mask.push_back((i % 3) == 2 ? 0.0f : 1.0f);
    }
    for (float m : mask) bias.push_back((m - 1.0f) * 1e9f);
  }

  Gatv2Operands operands() const {
    Gatv2Operands ops;
    ops.key_count = 2;
    ops.value_count = 2;
    // src viewed [rows, Q, D], gathered on rows by index[b, e]: the row for (b, q, e).
    Gatv2Rows gathered;
    gathered.index_extent = rows;
    gathered.index_step = q * kD;
    gathered.stride[1] = kD;
    gathered.index_stride[0] = e;
    gathered.index_stride[2] = 1;
    gathered.index = index.data();
    Gatv2Rows edge;
    edge.stride[0] = e * kD;
    edge.stride[2] = kD;
    ops.key[0] = gathered;
    ops.key[0].data = key_src.data();
    ops.key[1] = edge;
    ops.key[1].data = key_edge.data();
    ops.value[0] = gathered;
    ops.value[0].data = value_src.data();
    ops.value[1] = edge;
    ops.value[1].data = value_edge.data();
    return ops;
  }

  Gatv2Shape shape() const {
    Gatv2Shape s;
    s.batch = b;
    s.queries = q;
    s.keys = e;
    s.query_stride[0] = q * kD;
    s.query_stride[1] = kD;
    s.bias_stride[0] = e;  // bias [B, 1, E, 1]
    s.bias_stride[2] = 1;
    s.alpha = 0.2f;
    return s;
  }

  // The unfused graph: Gather, Transpose, Add, Add, LeakyRelu, MatMul, Add,
  // Softmax, Mul, ReduceSum, each into its own buffer.
  std::vector<float> reference() const {
    const int64_t dh = kD / kH;
    std::vector<float> k(static_cast<size_t>(b * q * e * kD)), v(k.size()), z(k.size());
    for (int64_t i = 0; i < b; ++i) {
      for (int64_t j = 0; j < q; ++j) {
        for (int64_t n = 0; n < e; ++n) {
          const int64_t row = index[static_cast<size_t>(i * e + n)];
          for (int d = 0; d < kD; ++d) {
            const size_t at = static_cast<size_t>(((i * q + j) * e + n) * kD + d);
            k[at] = key_src[static_cast<size_t>((row * q + j) * kD + d)] +
                    key_edge[static_cast<size_t>((i * e + n) * kD + d)];
            v[at] = value_src[static_cast<size_t>((row * q + j) * kD + d)] +
                    value_edge[static_cast<size_t>((i * e + n) * kD + d)];
            const float x = query[static_cast<size_t>((i * q + j) * kD + d)] + k[at];
            z[at] = x >= 0.0f ? x : x * 0.2f;
          }
        }
      }
    }
    std::vector<float> s(static_cast<size_t>(b * q * e * kH));
    for (int64_t r = 0; r < b * q * e; ++r) {
      for (int h = 0; h < kH; ++h) {
        float acc = 0.0f;
        for (int d = 0; d < kD; ++d)
          acc += z[static_cast<size_t>(r * kD + d)] * weight[static_cast<size_t>(d * kH + h)];
        const int64_t i = r / (q * e);
        const int64_t n = r % e;
        s[static_cast<size_t>(r * kH + h)] = acc + bias[static_cast<size_t>(i * e + n)];
      }
    }
    std::vector<float> a(s.size());
    softmax<float>(b * q, e, kH, s.data(), a.data());
    std::vector<float> out(static_cast<size_t>(b * q * kD), 0.0f);
    for (int64_t r = 0; r < b * q; ++r) {
      for (int64_t n = 0; n < e; ++n) {
        for (int d = 0; d < kD; ++d) {
          out[static_cast<size_t>(r * kD + d)] +=
              a[static_cast<size_t>((r * e + n) * kH + d / dh)] *
              v[static_cast<size_t>((r * e + n) * kD + d)];
        }
      }
    }
    return out;
  }
};

template <class C>
class Gatv2 : public ::testing::Test {};
// D = 16 over 2 heads and 4 keys; the model's D = 64 over 4 heads and 19
// keys (a part-filled vector of scores); more heads than the narrowest vector
// has lanes, and more keys than two vectors of the widest.
using Shapes = ::testing::Types<Case<16, 2, 4>, Case<64, 4, 19>, Case<32, 8, 33>>;
TYPED_TEST_SUITE(Gatv2, Shapes);

TYPED_TEST(Gatv2, GatheredKeysWithEdgesAndMaskMatchTheUnfusedGraph) {
  std::mt19937 rng(7);
  const TypeParam c(&rng);
  std::vector<float> out(static_cast<size_t>(c.b * c.q * TypeParam::kD));
  const int64_t bad = gatv2_attention_f32<TypeParam::kD, TypeParam::kH>(
      c.shape(), c.query.data(), c.operands(), c.weight.data(), c.bias.data(), out.data());
  EXPECT_EQ(bad, 0);
  const std::vector<float> want = c.reference();
  for (size_t i = 0; i < out.size(); ++i) EXPECT_NEAR(out[i], want[i], 1e-5f) << i;
}

TYPED_TEST(Gatv2, PlainKeysWithoutBiasMatchTheUnfusedGraph) {
  std::mt19937 rng(11);
  TypeParam c(&rng);
  // Every key present and every index the identity of a one-mode source.
  for (float& x : c.bias) x = 0.0f;
  std::vector<float> out(static_cast<size_t>(c.b * c.q * TypeParam::kD));
  gatv2_attention_f32<TypeParam::kD, TypeParam::kH>(c.shape(), c.query.data(), c.operands(),
                                                    c.weight.data(), c.bias.data(), out.data());
  std::vector<float> no_bias(out.size());
  gatv2_attention_f32<TypeParam::kD, TypeParam::kH>(c.shape(), c.query.data(), c.operands(),
                                                    c.weight.data(), nullptr, no_bias.data());
  for (size_t i = 0; i < out.size(); ++i) EXPECT_FLOAT_EQ(out[i], no_bias[i]) << i;
  const std::vector<float> want = c.reference();
  for (size_t i = 0; i < out.size(); ++i) EXPECT_NEAR(out[i], want[i], 1e-5f) << i;
}

TYPED_TEST(Gatv2, OutOfRangeIndexReadsZerosAndIsCounted) {
  std::mt19937 rng(3);
  TypeParam c(&rng);
  c.index[1] = 99;  // agent 0, key 1: out of range
  c.index[2] = -1;  // negative counts from the end, as ONNX Gather says
  std::vector<float> out(static_cast<size_t>(c.b * c.q * TypeParam::kD));
  const int64_t bad = gatv2_attention_f32<TypeParam::kD, TypeParam::kH>(
      c.shape(), c.query.data(), c.operands(), c.weight.data(), c.bias.data(), out.data());
  // Only the first key source is gathered; its bad row is read once per query (Q = 2).
  EXPECT_EQ(bad, c.q);
  for (float x : out) EXPECT_TRUE(std::isfinite(x));
  // The reference with the bad row replaced by zeros.
  TypeParam zeroed = c;
  zeroed.key_src.resize(static_cast<size_t>((c.rows + 1) * c.q * TypeParam::kD), 0.0f);
  zeroed.value_src.resize(zeroed.key_src.size(), 0.0f);
  zeroed.rows += 1;
  zeroed.index[1] = c.rows;  // the appended zero row
  zeroed.index[2] = c.rows - 1;
  const std::vector<float> want = zeroed.reference();
  for (size_t i = 0; i < out.size(); ++i) EXPECT_NEAR(out[i], want[i], 1e-5f) << i;
}

TYPED_TEST(Gatv2, NoKeysGivesZerosAsASumOverAnEmptyAxis) {
  std::mt19937 rng(5);
  const TypeParam c(&rng);
  Gatv2Shape s = c.shape();
  s.keys = 0;
  std::vector<float> out(static_cast<size_t>(c.b * c.q * TypeParam::kD), std::nanf(""));
  const int64_t bad = gatv2_attention_f32<TypeParam::kD, TypeParam::kH>(
      s, c.query.data(), c.operands(), c.weight.data(), c.bias.data(), out.data());
  EXPECT_EQ(bad, 0);
  for (float x : out) EXPECT_EQ(x, 0.0f);
}

}  // namespace
}  // namespace i2x::kernels
