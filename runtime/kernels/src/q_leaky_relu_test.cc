// Integer LeakyReLU over every int8 and int16 input for several slopes and
// scale ratios, against the int64 reference and within half a unit (plus the
// guard bits' 2^-16) of the exact real result.
#include "i2x/kernels/q_leaky_relu.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "q_reference_for_test.h"

namespace i2x::kernels {
namespace {

struct Case {
  double scale_x, scale_y, alpha;
};
// Same scale, the model's slope 0.2 and ONNX's default 0.01, slope 0 (ReLU),
// an output scale that grows or shrinks the range (saturating), slope 1.
const Case kCases[] = {{1.0, 1.0, 0.2},   {1.0, 1.0, 0.01}, {1.0, 1.0, 0.0}, {0.01, 0.02, 0.2},
                       {0.02, 0.01, 0.2}, {1.0, 3.0, 0.5},  {1.0, 1.0, 1.0}, {0.001, 0.256, 0.2}};

template <class TIn, class TOut>
void check_every_input(const Case& c) {
  const QLeakyRelu p = q_leaky_relu_params(c.scale_x, c.scale_y, c.alpha);
  std::vector<TIn> x;
  for (int32_t v = -kQMax<TIn> - 1; v <= kQMax<TIn>; ++v) x.push_back(static_cast<TIn>(v));
  std::vector<TOut> y(x.size());
  q_leaky_relu(static_cast<int64_t>(x.size()), x.data(), p, y.data());
  for (size_t i = 0; i < x.size(); ++i) {
    const QuantizedMultiplier& m = x[i] >= 0 ? p.positive : p.negative;
    const int64_t want = qref::sat(qref::mbqm_small(x[i], m.multiplier, m.shift), kQMax<TOut>);
    ASSERT_EQ(y[i], want) << int{x[i]} << " alpha " << c.alpha;
    // Within 0.5 + 2^-(h+1) units of the real value (the guard bits), plus
    // the multiplier's own 2^-31 relative error (under 1e-5 units here).
    const double real = (x[i] >= 0 ? x[i] : x[i] * c.alpha) * c.scale_x / c.scale_y;
    const double clamped = std::fmax(-kQMax<TOut>, std::fmin(kQMax<TOut>, real));
    const double bound = 0.5 + std::ldexp(1.0, -small_multiplier_headroom(m) - 1) + 1e-5;
    ASSERT_LE(std::abs(y[i] - clamped), bound) << int{x[i]} << " alpha " << c.alpha;
  }
}

TEST(QLeakyRelu, EveryInt8Input) {
  for (const Case& c : kCases) check_every_input<int8_t, int8_t>(c);
}

TEST(QLeakyRelu, EveryInt16Input) {
  for (const Case& c : kCases) {
    check_every_input<int16_t, int16_t>(c);
    check_every_input<int16_t, int8_t>(c);
  }
}

TEST(QLeakyRelu, IdentityScalesKeepPositivesExactly) {
  const QLeakyRelu p = q_leaky_relu_params(0.5, 0.5, 0.2);
  for (int32_t x = 0; x <= 32767; ++x) ASSERT_EQ(q_leaky_relu_one<int16_t>(x, p), x);
  EXPECT_EQ(q_leaky_relu_one<int16_t>(-5, p), -1);
  // The guard bits at work: -8 * 0.2 = -1.6 would be -6.4 / 4 without them,
  // rounded twice to -1; with 15 more bits it rounds once, to -2.
  EXPECT_EQ(q_leaky_relu_one<int16_t>(-8, p), -2);
  EXPECT_EQ(q_leaky_relu_one<int16_t>(-13, p), -3);                 // -2.6
  EXPECT_EQ(multiply_by_quantized_multiplier(-8, p.negative), -1);  // the plain form
  q_leaky_relu<int8_t, int8_t>(0, nullptr, p, nullptr);
}

}  // namespace
}  // namespace i2x::kernels
