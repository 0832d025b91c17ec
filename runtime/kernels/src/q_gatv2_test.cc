// The integer GATv2 kernel against the unfused graph's integer arithmetic,
// step by step with every [B, Q, E, D] intermediate materialised and the
// int64 floor-division reference (bit for bit), and against the float
// kernel on the dequantized operands within a bound derived below.
#include "i2x/kernels/q_gatv2.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "i2x/kernels/gatv2.h"
#include "q_reference_for_test.h"
#include "q_softmax_reference_for_test.h"

namespace i2x::kernels {
namespace {

int64_t mbqm(int64_t x, const QuantizedMultiplier& m) {
  return qref::mbqm(static_cast<int32_t>(x), m.multiplier, m.shift);
}

// The model's spatial attention, as gatv2_test.cc's Case: B agents, Q modes;
// keys of agent b in mode q are src[index[b, e], q] plus edge[b, e]; values
// likewise; a mask [B, E] and an int16 bias [B, 1, E, H].
template <int D, int H, int E, class TV = int16_t>
struct Case {
  static constexpr int kD = D;
  static constexpr int kH = H;
  int64_t b = 3, q = 2, e = E, rows = 5;
  bool with_bias = true, second_key = true, second_value = true;
  std::vector<int16_t> query, key_src, key_edge, bias;
  std::vector<TV> value_src, value_edge;
  std::vector<int8_t> weight;
  std::vector<uint8_t> mask;
  std::vector<int64_t> index;
  // Scales: inputs of ranges 2, 1.5, 0.5; z of their sum; weights per head.
  double s_q = 2.0 / 32767, s_k[2] = {1.5 / 32767, 0.5 / 32767}, s_z = 4.0 / 32767;
  double s_v[2] = {1.0 / kQMax<TV>, 0.5 / kQMax<TV>}, s_out = 1.5 / 32767, s_score = 0;
  std::vector<double> s_w;
  std::vector<QuantizedMultiplier> score_requant;
  QGatv2Params p{};

  explicit Case(std::mt19937* rng) {
    std::uniform_int_distribution<int32_t> v16(-32767, 32767), v8(-127, 127),
        vv(-kQMax<TV>, kQMax<TV>), vb(-3000, 3000);
    auto fill16 = [&](std::vector<int16_t>* x, size_t n) {
      x->resize(n);
      for (auto& v : *x) v = static_cast<int16_t>(v16(*rng));
    };
    auto fillv = [&](std::vector<TV>* x, size_t n) {
      x->resize(n);
      for (auto& v : *x) v = static_cast<TV>(vv(*rng));
    };
    fill16(&query, static_cast<size_t>(b * q * kD));
    fill16(&key_src, static_cast<size_t>(rows * q * kD));
    fill16(&key_edge, static_cast<size_t>(b * e * kD));
    fillv(&value_src, static_cast<size_t>(rows * q * kD));
    fillv(&value_edge, static_cast<size_t>(b * e * kD));
    weight.resize(static_cast<size_t>(kD * kH));
    for (auto& v : weight) v = static_cast<int8_t>(v8(*rng));
    bias.resize(static_cast<size_t>(b * e * kH));
    for (auto& v : bias) v = static_cast<int16_t>(vb(*rng));
    std::uniform_int_distribution<int64_t> pick(0, rows - 1);
    for (int64_t i = 0; i < b * e; ++i) {
      index.push_back(pick(*rng));
      mask.push_back((i % 3) == 2 ? 0 : 1);
    }
    double widest = 0;  // the largest |score| possible: |z| <= 4 times sum |w|
    for (int h = 0; h < kH; ++h) {
      s_w.push_back((0.2 + 0.1 * h) / 127);
      double sum = 0;
      for (int d = 0; d < kD; ++d) sum += std::abs(weight[static_cast<size_t>(d * kH + h)]);
      widest = std::max(widest, 4.0 * sum * s_w.back());
    }
    s_score = widest / 4 / 32767;  // a quarter of it: saturation is possible, rarely met
    for (int h = 0; h < kH; ++h)
      score_requant.push_back(quantize_multiplier(s_z * s_w[h] / s_score));
    p.query_to_wide = quantize_multiplier(s_q * 256 / s_z);
    p.key_to_wide[0] = quantize_multiplier(s_k[0] * 256 / s_z);
    p.key_to_wide[1] = quantize_multiplier(s_k[1] * 256 / s_z);
    p.alpha = quantize_multiplier(0.2);
    p.score_requant = score_requant.data();
    p.softmax = q_softmax_params(s_score);
    p.value_to_wide[0] = quantize_multiplier(s_v[0] * 256 / (32767 * s_out));
    p.value_to_wide[1] = quantize_multiplier(s_v[1] * 256 / (32767 * s_out));
  }

  template <class T, class Rows>
  Rows gathered(const T* data) const {
    Rows r;
    r.data = data;
    r.index = index.data();
    r.index_extent = rows;
    r.index_step = q * kD;
    r.stride[1] = kD;
    r.index_stride[0] = e;
    r.index_stride[2] = 1;
    return r;
  }
  template <class T, class Rows>
  Rows edge(const T* data) const {
    Rows r;
    r.data = data;
    r.stride[0] = e * kD;
    r.stride[2] = kD;
    return r;
  }

  QGatv2Operands<int16_t, TV> operands() const {
    QGatv2Operands<int16_t, TV> ops;
    ops.key_count = second_key ? 2 : 1;
    ops.value_count = second_value ? 2 : 1;
    ops.key[0] = gathered<int16_t, QGatv2Rows<int16_t>>(key_src.data());
    ops.key[1] = edge<int16_t, QGatv2Rows<int16_t>>(key_edge.data());
    ops.value[0] = gathered<TV, QGatv2Rows<TV>>(value_src.data());
    ops.value[1] = edge<TV, QGatv2Rows<TV>>(value_edge.data());
    return ops;
  }

  QGatv2Shape shape() const {
    QGatv2Shape s;
    s.batch = b;
    s.queries = q;
    s.keys = e;
    s.query_stride[0] = q * kD;
    s.query_stride[1] = kD;
    s.mask_stride[0] = e;  // mask [B, 1, E]
    s.mask_stride[2] = 1;
    s.bias_stride[0] = e * kH;  // bias [B, 1, E, H]
    s.bias_stride[2] = kH;
    s.bias_stride[3] = 1;
    return s;
  }

  std::vector<int16_t> run(int64_t* bad) const {
    std::vector<int16_t> out(static_cast<size_t>(b * q * kD), 999);
    *bad = q_gatv2_attention<kD, kH>(shape(), query.data(), operands(), weight.data(), mask.data(),
                                     with_bias ? bias.data() : nullptr, p, out.data());
    return out;
  }

  int64_t row_of(int64_t i, int64_t n) const {
    const int64_t r = index[static_cast<size_t>(i * e + n)];
    return r < 0 ? r + rows : r;
  }

  // The unfused graph in integers: Gather, Add (rescaled), LeakyRelu, MatMul,
  // requantize, Add bias, masked Softmax, Mul, ReduceSum, requantize.
  std::vector<int16_t> reference() const {
    const int64_t keys = std::min<int64_t>(e, kQGatv2MaxKeys);
    std::vector<int16_t> out(static_cast<size_t>(b * q * kD), 0);
    if (keys == 0) return out;
    const int dh = kD / kH;
    for (int64_t i = 0; i < b; ++i) {
      for (int64_t j = 0; j < q; ++j) {
        std::vector<std::vector<int16_t>> scores(kH, std::vector<int16_t>(keys));
        std::vector<uint8_t> keep(static_cast<size_t>(keys));
        std::vector<std::vector<int64_t>> v(static_cast<size_t>(keys),
                                            std::vector<int64_t>(2 * kD));
        for (int64_t n = 0; n < keys; ++n) {
          const int64_t row = row_of(i, n);
          const bool ok = row >= 0 && row < rows;
          std::vector<int64_t> z(kD);
          for (int d = 0; d < kD; ++d) {
            const int64_t k0 = ok ? key_src[static_cast<size_t>((row * q + j) * kD + d)] : 0;
            const int64_t k1 = second_key ? key_edge[static_cast<size_t>((i * e + n) * kD + d)] : 0;
            const int64_t x = query[static_cast<size_t>((i * q + j) * kD + d)];
            int64_t w = qref::sat(
                mbqm(x, p.query_to_wide) + mbqm(k0, p.key_to_wide[0]) + mbqm(k1, p.key_to_wide[1]),
                qref::kInt32Max);
            if (w < 0) w = mbqm(w, p.alpha);
            z[static_cast<size_t>(d)] = qref::sat(qref::rdbpot(w, 8), 32767);
            v[static_cast<size_t>(n)][static_cast<size_t>(d)] =
                ok ? value_src[static_cast<size_t>((row * q + j) * kD + d)] : 0;
            v[static_cast<size_t>(n)][static_cast<size_t>(kD + d)] =
                second_value ? value_edge[static_cast<size_t>((i * e + n) * kD + d)] : 0;
          }
          for (int h = 0; h < kH; ++h) {
            int64_t acc = 0;
            for (int d = 0; d < kD; ++d) {
              acc += z[static_cast<size_t>(d)] * weight[static_cast<size_t>(d * kH + h)];
            }
            int64_t s = mbqm(acc, score_requant[static_cast<size_t>(h)]);
            if (with_bias) s += bias[static_cast<size_t>((i * e + n) * kH + h)];
            scores[static_cast<size_t>(h)][static_cast<size_t>(n)] =
                static_cast<int16_t>(qref::sat(s, 32767));
          }
          keep[static_cast<size_t>(n)] = mask[static_cast<size_t>(i * e + n)];
        }
        for (int d = 0; d < kD; ++d) {
          const std::vector<int16_t> a =
              qref::reference_row(scores[static_cast<size_t>(d / dh)], keep, p.softmax);
          int64_t u[2] = {0, 0};
          for (int64_t n = 0; n < keys; ++n) {
            for (int t = 0; t < 2; ++t) {
              u[t] += a[static_cast<size_t>(n)] *
                      v[static_cast<size_t>(n)][static_cast<size_t>(t * kD + d)];
            }
          }
          const int64_t w = qref::sat(
              mbqm(u[0], p.value_to_wide[0]) + mbqm(u[1], p.value_to_wide[1]), qref::kInt32Max);
          out[static_cast<size_t>((i * q + j) * kD + d)] =
              static_cast<int16_t>(qref::sat(qref::rdbpot(w, 8), 32767));
        }
      }
    }
    return out;
  }
};

template <class C>
class QGatv2 : public ::testing::Test {};
// As gatv2_test.cc: D = 16 over 2 heads and 4 keys; the model's D = 64 over
// 4 heads and 19 keys; 8 heads of 4 over 33 keys; int8 values; more keys
// than the kernel reads.
using Shapes = ::testing::Types<Case<16, 2, 4>, Case<64, 4, 19>, Case<32, 8, 33>,
                                Case<64, 4, 16, int8_t>, Case<16, 2, 130>>;
TYPED_TEST_SUITE(QGatv2, Shapes);

TYPED_TEST(QGatv2, MatchesTheUnfusedIntegerGraphBitForBit) {
  std::mt19937 rng(71);
  TypeParam c(&rng);
  for (int variant = 0; variant < 4; ++variant) {
    c.with_bias = variant % 2 == 0;
    c.second_key = variant != 1;
    c.second_value = variant != 2;
    int64_t bad = -1;
    ASSERT_EQ(c.run(&bad), c.reference()) << "variant " << variant;
    EXPECT_EQ(bad, 0);
  }
}

TYPED_TEST(QGatv2, OutOfRangeIndicesReadZerosAndAreCounted) {
  std::mt19937 rng(72);
  TypeParam c(&rng);
  c.index[1] = c.rows;       // out of range
  c.index[2] = -1;           // the last row
  c.index[3] = -c.rows - 1;  // out of range
  int64_t bad = 0;
  ASSERT_EQ(c.run(&bad), c.reference());
  // Counted once per key read, for every query (mode) that reads it.
  const int64_t keys = std::min<int64_t>(c.e, kQGatv2MaxKeys);
  const int64_t read = (1 < keys ? 1 : 0) + (3 < keys ? 1 : 0);
  EXPECT_EQ(bad, read * c.q);
}

TYPED_TEST(QGatv2, AFullyMaskedQueryWeighsItsKeysUniformly) {
  std::mt19937 rng(73);
  TypeParam c(&rng);
  for (int64_t n = 0; n < c.e; ++n) c.mask[static_cast<size_t>(n)] = 0;  // agent 0
  int64_t bad = 0;
  const std::vector<int16_t> out = c.run(&bad);
  ASSERT_EQ(out, c.reference());
}

// Against the float kernel on the dequantized operands. The integer path's
// errors: z within 1 unit of s_z (the wide sum carries 8 fraction bits, its
// roundings add under 0.02 units, the final one 0.5, LeakyReLU's within the
// wide unit), so a score is within s_z sum_d |W[d, h]| + 1.5 s_score
// (requantization, double rounding) of float's: call that ds. The weights
// then err by at most 2 ds relative (numerator and sum) plus the softmax's
// own 8e-4 (q_softmax_test), and out_d by 2 ds max_e |v_e,d| + 8e-4
// sum_e |v_e,d| + 1.5 s_out (the value sums are exact; their requantization
// and final rounding).
TYPED_TEST(QGatv2, StaysWithinTheDerivedBoundOfTheFloatKernel) {
  if constexpr (TypeParam::kD % 16 != 0) return;
  std::mt19937 rng(74);
  TypeParam c(&rng);
  constexpr int D = TypeParam::kD, H = TypeParam::kH;
  auto dq = [](const auto& x, double s) {
    std::vector<float> f(x.size());
    for (size_t i = 0; i < x.size(); ++i) f[i] = static_cast<float>(x[i] * s);
    return f;
  };
  const std::vector<float> query = dq(c.query, c.s_q), ksrc = dq(c.key_src, c.s_k[0]),
                           kedge = dq(c.key_edge, c.s_k[1]), vsrc = dq(c.value_src, c.s_v[0]),
                           vedge = dq(c.value_edge, c.s_v[1]);
  std::vector<float> weight(c.weight.size()), bias(c.bias.size());
  double ds = 0;
  for (int h = 0; h < H; ++h) {
    double sum = 0;
    for (int d = 0; d < D; ++d) {
      const size_t i = static_cast<size_t>(d * H + h);
      weight[i] = static_cast<float>(c.weight[i] * c.s_w[static_cast<size_t>(h)]);
      sum += std::abs(weight[i]);
    }
    ds = std::max(ds, c.s_z * sum + 1.5 * c.s_score);
  }
  for (size_t i = 0; i < bias.size(); ++i) {
    const size_t key = i / H;  // bias [B, E, H], mask [B, E]
    bias[i] = static_cast<float>(c.bias[i] * c.s_score) + (c.mask[key] - 1.0f) * 1e9f;
  }
  Gatv2Operands ops;
  ops.key_count = ops.value_count = 2;
  ops.key[0] = c.template gathered<float, Gatv2Rows>(ksrc.data());
  ops.key[1] = c.template edge<float, Gatv2Rows>(kedge.data());
  ops.value[0] = c.template gathered<float, Gatv2Rows>(vsrc.data());
  ops.value[1] = c.template edge<float, Gatv2Rows>(vedge.data());
  Gatv2Shape s;
  s.batch = c.b;
  s.queries = c.q;
  s.keys = c.e;
  s.query_stride[0] = c.q * D;
  s.query_stride[1] = D;
  s.bias_stride[0] = c.e * H;
  s.bias_stride[2] = H;
  s.bias_stride[3] = 1;
  s.alpha = 0.2f;
  std::vector<float> want(static_cast<size_t>(c.b * c.q * D));
  gatv2_attention_f32<D, H>(s, query.data(), ops, weight.data(), bias.data(), want.data());
  int64_t bad = 0;
  const std::vector<int16_t> got = c.run(&bad);
  const int64_t keys = std::min<int64_t>(c.e, kQGatv2MaxKeys);
  double worst = 0, worst_units = 0;
  for (int64_t i = 0; i < c.b; ++i) {
    for (int64_t j = 0; j < c.q; ++j) {
      for (int d = 0; d < D; ++d) {
        double vmax = 0, vsum = 0;
        for (int64_t n = 0; n < keys; ++n) {
          const int64_t row = c.row_of(i, n);
          const double v = std::abs(vsrc[static_cast<size_t>((row * c.q + j) * D + d)] +
                                    vedge[static_cast<size_t>((i * c.e + n) * D + d)]);
          vmax = std::max(vmax, v);
          vsum += v;
        }
        const double bound = 2 * ds * vmax + 8e-4 * vsum + 1.5 * c.s_out;
        const size_t at = static_cast<size_t>((i * c.q + j) * D + d);
        const double error = std::abs(got[at] * c.s_out - want[at]);
        ASSERT_LE(error, bound) << i << "," << j << "," << d;
        worst = std::max(worst, error / bound);
        worst_units = std::max(worst_units, error / c.s_out);
      }
    }
  }
  // The bound is a worst case (every z error aligned with its weight's
  // sign); the measured error is far below it.
  qref::report("gatv2_worst_error_over_bound", worst);
  qref::report("gatv2_worst_error_output_units", worst_units);
}

TEST(QGatv2Edges, NoKeysGivesZeros) {
  std::mt19937 rng(75);
  Case<16, 2, 4> c(&rng);
  c.e = 0;
  int64_t bad = -1;
  const std::vector<int16_t> out = c.run(&bad);
  EXPECT_EQ(bad, 0);
  for (int16_t v : out) ASSERT_EQ(v, 0);
}

}  // namespace
}  // namespace i2x::kernels
