// Golden bits of every integer kernel: each runs on data from a fixed
// integer generator (xorshift, no <random> distribution, whose output the
// standard leaves to the library) and the FNV-1a hash of its output bytes
// must equal the committed one. The host, qemu-aarch64 and qemu-arm builds
// run this same test: it is what "the same bits on every target" means for
// the kernels, beside each kernel's own test against its reference.
//
// A hash changes only when a kernel's definition changes; then the new
// value comes with the change that explains it (the README's conventions).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "i2x/kernels/q_elementwise.h"
#include "i2x/kernels/q_gatv2.h"
#include "i2x/kernels/q_gemm.h"
#include "i2x/kernels/q_layer_norm.h"
#include "i2x/kernels/q_leaky_relu.h"
#include "i2x/kernels/q_requantize.h"
#include "i2x/kernels/q_sincos.h"
#include "i2x/kernels/q_softmax.h"

namespace i2x::kernels {
namespace {

struct Xorshift {
  uint64_t s = 0x9E3779B97F4A7C15u;
  uint64_t next() {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
  }
  // Uniform enough in [lo, hi] for test data (modulo bias is irrelevant here).
  int32_t in(int32_t lo, int32_t hi) {
    return lo + static_cast<int32_t>(next() % static_cast<uint64_t>(int64_t{hi} - lo + 1));
  }
};

template <class T>
std::vector<T> fill(Xorshift* g, size_t n, int32_t lo, int32_t hi) {
  std::vector<T> v(n);
  for (T& x : v) x = static_cast<T>(g->in(lo, hi));
  return v;
}

struct Fnv {
  uint64_t h = 0xcbf29ce484222325u;
  template <class T>
  void add(const std::vector<T>& v) {
    // A hash of a constant output would prove little: every output varies.
    if (v.size() > 1) {
      EXPECT_NE(*std::min_element(v.begin(), v.end()), *std::max_element(v.begin(), v.end()));
    }
    // Little-endian bytes whatever the target, one value at a time.
    for (T x : v) {
      auto u = static_cast<std::make_unsigned_t<T>>(x);
      for (size_t b = 0; b < sizeof(T); ++b) {
        h ^= static_cast<uint8_t>(u >> (8 * b));
        h *= 0x100000001b3u;
      }
    }
  }
};

uint64_t fixedpoint_hash() {
  Xorshift g;
  Fnv f;
  std::vector<int32_t> y;
  for (int i = 0; i < 100000; ++i) {
    const int32_t x = static_cast<int32_t>(g.next());
    const int32_t m = static_cast<int32_t>(g.next());
    const int32_t shift = g.in(-31, 30);
    y.push_back(multiply_by_quantized_multiplier(x >> (i % 31), {m, shift}));
    y.push_back(saturating_rounding_doubling_high_mul(x, m));
    y.push_back(rounding_divide_by_pot(x, i % 32));
  }
  f.add(y);
  return f.h;
}

uint64_t requantize_hash() {
  Xorshift g;
  Fnv f;
  std::vector<int16_t> x(65536);
  for (int32_t v = 0; v < 65536; ++v) x[static_cast<size_t>(v)] = static_cast<int16_t>(v - 32768);
  for (double r : {0.003, 0.5, 1.0, 3.7, -0.25}) {
    std::vector<int8_t> y(x.size());
    q_rescale(static_cast<int64_t>(x.size()), x.data(), quantize_multiplier(r), y.data());
    f.add(y);
  }
  const std::vector<int32_t> acc = fill<int32_t>(&g, 4096, -(1 << 28), 1 << 28);
  std::vector<QuantizedMultiplier> m;
  for (int c = 0; c < 64; ++c) m.push_back(quantize_multiplier(1e-6 * (c + 1)));
  std::vector<int16_t> y16(acc.size());
  q_requantize(64, 64, acc.data(), m.data(), 1, y16.data());
  f.add(y16);
  return f.h;
}

uint64_t gemm_hash() {
  Xorshift g;
  Fnv f;
  const int64_t m = 37, n = 29, k = 67;
  const auto a8 = fill<int8_t>(&g, m * k, -127, 127);
  const auto a16 = fill<int16_t>(&g, m * k, -32767, 32767);
  const auto b = fill<int8_t>(&g, k * n, -127, 127);
  const auto bias = fill<int32_t>(&g, n, -100000, 100000);
  std::vector<QuantizedMultiplier> rq;
  for (int64_t j = 0; j < n; ++j) rq.push_back(quantize_multiplier(0.0007 * (1 + j % 5)));
  QGemmEpilogue e;
  e.bias = bias.data();
  e.requant = rq.data();
  e.activation = Activation::kLeakyRelu;
  e.alpha = quantize_multiplier(0.2);
  std::vector<int8_t> c8(m * n);
  q_gemm(m, n, k, a8.data(), k, b.data(), n, c8.data(), n, e);
  f.add(c8);
  e.activation = Activation::kRelu;
  for (auto& q : rq) q = quantize_multiplier(0.0007 * 2 / 256);  // int16 x int8 sums
  std::vector<int16_t> c16(m * n);
  q_gemm(m, n, k, a16.data(), k, b.data(), n, c16.data(), n, e);
  f.add(c16);
  return f.h;
}

uint64_t activation_hash() {
  Fnv f;
  std::vector<int16_t> x(65536);
  for (int32_t v = 0; v < 65536; ++v) x[static_cast<size_t>(v)] = static_cast<int16_t>(v - 32768);
  std::vector<int16_t> y(x.size());
  q_leaky_relu(static_cast<int64_t>(x.size()), x.data(), q_leaky_relu_params(1.0, 0.8, 0.2),
               y.data());
  f.add(y);
  std::vector<int32_t> e(65537);
  for (int32_t t = 0; t <= 65536; ++t) e[static_cast<size_t>(t)] = q_exp_neg_q4_12(t);
  f.add(e);
  std::vector<int16_t> s(65536);
  for (uint32_t p = 0; p < 65536; ++p) s[p] = q_sin_turns(p);
  f.add(s);
  std::vector<QPhase> ph = {q_phase_params(0.01 / 120), q_phase_params(0.03 / 120)};
  q_sincos<int16_t>(32768, 2, x.data(), ph.data(), 1, true, y.data());
  f.add(y);
  return f.h;
}

uint64_t softmax_layer_norm_hash() {
  Xorshift g;
  Fnv f;
  const int64_t rows = 50, n = 19;
  const auto x = fill<int16_t>(&g, rows * n, -32767, 32767);
  const auto mask = fill<uint8_t>(&g, rows * n, 0, 1);
  std::vector<int16_t> y(x.size());
  q_softmax(rows, n, x.data(), mask.data(), n, q_softmax_params(12.0 / 32767), y.data());
  f.add(y);
  const int64_t inner = 64;
  const auto xl = fill<int16_t>(&g, rows * inner, -20000, 20000);
  std::vector<QuantizedMultiplier> gamma;
  std::vector<int32_t> beta;
  for (int64_t i = 0; i < inner; ++i) {
    gamma.push_back(q_layer_norm_gamma(0.5 + 0.01 * i, 6.0 / 32767));
    beta.push_back(q_layer_norm_beta(0.01 * (i - 32), 6.0 / 32767));
  }
  std::vector<int16_t> yl(xl.size());
  EXPECT_TRUE(q_layer_norm(rows, inner, xl.data(),
                           {q_layer_norm_epsilon(1e-5, 0.001), gamma.data(), beta.data()},
                           yl.data()));
  f.add(yl);
  return f.h;
}

uint64_t elementwise_hash() {
  Xorshift g;
  Fnv f;
  BroadcastShape s;
  s.rank = 2;
  s.dims[0] = 33;
  s.dims[1] = 17;
  s.strides[0][0] = 17;
  s.strides[0][1] = 1;
  s.strides[1][1] = 1;  // b broadcast over rows
  const auto a = fill<int16_t>(&g, 33 * 17, -32767, 32767);
  const auto b = fill<int8_t>(&g, 17, -127, 127);
  std::vector<int16_t> y(a.size());
  q_add(s, a.data(), b.data(), q_add_params<int16_t, int8_t>(0.001, 0.02, 0.003), y.data());
  f.add(y);
  q_mul(s, a.data(), b.data(), q_mul_params(0.001, 0.02, 0.01), y.data());
  f.add(y);
  return f.h;
}

uint64_t gatv2_hash() {
  Xorshift g;
  Fnv f;
  constexpr int D = 64, H = 4;
  const int64_t b = 5, e = 19, rows = 7;
  const auto query = fill<int16_t>(&g, b * D, -32767, 32767);
  const auto key = fill<int16_t>(&g, rows * D, -32767, 32767);
  const auto edge = fill<int16_t>(&g, b * e * D, -32767, 32767);
  const auto value = fill<int16_t>(&g, rows * D, -32767, 32767);
  const auto weight = fill<int8_t>(&g, D * H, -127, 127);
  const auto mask = fill<uint8_t>(&g, b * e, 0, 1);
  std::vector<int64_t> index(static_cast<size_t>(b * e));
  for (auto& i : index) i = g.in(-1, static_cast<int32_t>(rows));  // rows is out of range
  QGatv2Operands<int16_t, int16_t> ops;
  ops.key_count = 2;
  ops.key[0].data = key.data();
  ops.key[0].index = index.data();
  ops.key[0].index_extent = rows;
  ops.key[0].index_step = D;
  ops.key[0].index_stride[0] = e;
  ops.key[0].index_stride[2] = 1;
  ops.key[1].data = edge.data();
  ops.key[1].stride[0] = e * D;
  ops.key[1].stride[2] = D;
  ops.value[0] = ops.key[0];
  ops.value[0].data = value.data();
  QGatv2Shape s;
  s.batch = b;
  s.keys = e;
  s.query_stride[0] = D;
  s.mask_stride[0] = e;
  s.mask_stride[2] = 1;
  std::vector<QuantizedMultiplier> score(H, quantize_multiplier(0.04));
  QGatv2Params p;
  p.query_to_wide = quantize_multiplier(0.5 * 256);
  p.key_to_wide[0] = quantize_multiplier(0.3 * 256);
  p.key_to_wide[1] = quantize_multiplier(0.2 * 256);
  p.alpha = quantize_multiplier(0.2);
  p.score_requant = score.data();
  p.softmax = q_softmax_params(10.0 / 32767);
  p.value_to_wide[0] = quantize_multiplier(256.0 / 32767);
  std::vector<int16_t> out(static_cast<size_t>(b * D));
  const int64_t bad = q_gatv2_attention<D, H>(s, query.data(), ops, weight.data(), mask.data(),
                                              nullptr, p, out.data());
  f.add(out);
  f.add(std::vector<int64_t>{bad});
  return f.h;
}

TEST(QGolden, EveryKernelGivesTheCommittedBits) {
  EXPECT_EQ(fixedpoint_hash(), 0xeae1595720aa4516u);
  EXPECT_EQ(requantize_hash(), 0xcf044b254e3f2d39u);
  EXPECT_EQ(gemm_hash(), 0x47e07f2fe4f99ba4u);
  EXPECT_EQ(activation_hash(), 0xfbd055d176b149c8u);
  EXPECT_EQ(softmax_layer_norm_hash(), 0xa81d8d1907434633u);
  EXPECT_EQ(elementwise_hash(), 0xee522cac583749acu);
  EXPECT_EQ(gatv2_hash(), 0x8760e56cd1400ed8u);
}

}  // namespace
}  // namespace i2x::kernels
