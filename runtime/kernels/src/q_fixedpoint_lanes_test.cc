// q_fixedpoint_lanes.h against q_fixedpoint.h, lane by lane: every lane-wise
// helper gives the scalar helper's value on seeded random and extreme int32
// inputs and on random multipliers (INT32_MIN, 0 and every shift included).
#include "i2x/kernels/q_fixedpoint_lanes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iterator>
#include <random>

#include "build_isa_for_test.h"

namespace i2x::kernels {
namespace {

constexpr int32_t kExtremes[] = {
    0,   1,    -1,    INT32_MAX, INT32_MIN, INT32_MIN + 1, 1 << 30,       -(1 << 30),
    127, -128, 32767, -32768,    255,       (1 << 23),     -(1 << 23) - 1};

QI32Vec random_lanes(std::mt19937* rng) {
  QI32Vec v;
  for (int i = 0; i < kQLanes; ++i) {
    const uint32_t kind = (*rng)() % 4;
    v[i] = kind == 0   ? kExtremes[(*rng)() % std::size(kExtremes)]
           : kind == 1 ? static_cast<int16_t>((*rng)())
                       : static_cast<int32_t>((*rng)());
  }
  return v;
}

// Lanes in [-x_max, x_max] (clamped to int32), a quarter each at the two
// bounds: the inputs a fused plan promises to handle exactly.
QI32Vec random_bounded_lanes(std::mt19937* rng, int64_t x_max) {
  QI32Vec x;
  for (int l = 0; l < kQLanes; ++l) {
    const uint32_t kind = (*rng)() % 4;
    const int64_t v = kind == 0 ? x_max : (kind == 1 ? -x_max : int64_t((*rng)()) % (x_max + 1));
    x[l] = static_cast<int32_t>(v > INT32_MAX ? INT32_MAX : v);
  }
  return x;
}

QuantizedMultiplier random_multiplier(std::mt19937* rng, int i) {
  QuantizedMultiplier m{static_cast<int32_t>((*rng)()), static_cast<int32_t>((*rng)() % 72) - 38};
  if (i % 7 == 0) m.multiplier = INT32_MIN;
  if (i % 11 == 0) m.multiplier = 0;
  if (i % 13 == 0)
    m = quantize_multiplier(std::ldexp(1.0 + ((*rng)() % 1000) / 1000.0, i % 40 - 25));
  return m;
}

TEST(I2X_SUITE(QFixedpointLanes), MultiplyMatchesBothScalarForms) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  std::mt19937 rng(11);
  for (int i = 0; i < 50000; ++i) {
    const QuantizedMultiplier m = random_multiplier(&rng, i);
    const QI32Vec x = random_lanes(&rng);
    const QI32Vec plain = q_vec_multiply(x, q_lane_plan(m));
    const QI32Vec small = q_vec_multiply(x, q_lane_plan_small(m));
    for (int l = 0; l < kQLanes; ++l) {
      ASSERT_EQ(plain[l], multiply_by_quantized_multiplier(x[l], m))
          << x[l] << " * {" << m.multiplier << ", " << m.shift << "}";
      ASSERT_EQ(small[l], multiply_small_by_quantized_multiplier(x[l], m))
          << x[l] << " * {" << m.multiplier << ", " << m.shift << "}";
    }
  }
}

TEST(I2X_SUITE(QFixedpointLanes), UnsaturatedMultiplyMatchesWhereProven) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  std::mt19937 rng(14);
  int proven = 0;
  for (int i = 0; i < 50000; ++i) {
    const QuantizedMultiplier m = random_multiplier(&rng, i);
    const QLanePlan p = q_lane_plan(m);
    // int8, int16 or an arbitrary int32 range, its ends included.
    const int64_t kind = i % 3;
    const int64_t hi = kind == 0 ? 127 : (kind == 1 ? 32767 : static_cast<int64_t>(rng() >> 1));
    const int64_t lo = kind == 2 ? -hi - static_cast<int64_t>(rng() % 2) : -hi - 1;
    if (!q_lane_unsaturated(p, lo, hi)) continue;
    ++proven;
    std::uniform_int_distribution<int64_t> in(lo, hi);
    QI32Vec x;
    for (int l = 0; l < kQLanes; ++l) {
      const uint32_t end = rng() % 4;
      x[l] = static_cast<int32_t>(end == 0 ? lo : (end == 1 ? hi : in(rng)));
    }
    const QI32Vec y = q_vec_multiply_unsaturated(x, p);
    for (int l = 0; l < kQLanes; ++l) {
      ASSERT_EQ(y[l], multiply_by_quantized_multiplier(x[l], m))
          << x[l] << " * {" << m.multiplier << ", " << m.shift << "}";
    }
  }
  EXPECT_GT(proven, 5000);
}

TEST(I2X_SUITE(QFixedpointLanes), PerLaneMultipliersMatch) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  std::mt19937 rng(15);
  for (int i = 0; i < 20000; ++i) {
    QuantizedMultiplier m[kQLanes];
    for (int l = 0; l < kQLanes; ++l) m[l] = random_multiplier(&rng, i * kQLanes + l);
    const QI32Vec x = random_lanes(&rng);
    const QI32Vec y = q_vec_multiply_lanes(x, q_lane_vec_plan(m, 1));
    for (int l = 0; l < kQLanes; ++l) {
      ASSERT_EQ(y[l], multiply_by_quantized_multiplier(x[l], m[l]))
          << x[l] << " * {" << m[l].multiplier << ", " << m[l].shift << "}";
    }
  }
}

// The fused plan where it applies (x86), both multiplier forms, inputs up to
// the promised bound; realistic multipliers on LayerNorm-sized inputs must
// take it on x86 (else the fast path silently went away).
TEST(I2X_SUITE(QFixedpointLanes), FusedMultiplyMatchesWhereItApplies) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  std::mt19937 rng(16);
  int taken = 0;
  for (int i = 0; i < 20000; ++i) {
    const bool small = i % 2 == 1;
    const int64_t x_max = int64_t{1} << (rng() % 31);
    QuantizedMultiplier m[kQLanes];
    for (int l = 0; l < kQLanes; ++l) {  // an index never 0 mod 7: INT32_MIN only as tested below
      m[l] = random_multiplier(&rng, static_cast<int>(rng() % 1000) * 7 + 1 + l % 6);
    }
    const QLaneFusedPlan f = q_lane_fused_plan(m, 1, small, x_max);
    if (!f.ok) continue;
    ++taken;
    const QI32Vec x = random_bounded_lanes(&rng, x_max);
    const QI32Vec y = q_vec_multiply_fused(x, f);
    for (int l = 0; l < kQLanes; ++l) {
      const int32_t want = small ? multiply_small_by_quantized_multiplier(x[l], m[l])
                                 : multiply_by_quantized_multiplier(x[l], m[l]);
      ASSERT_EQ(y[l], want) << x[l] << " * {" << m[l].multiplier << ", " << m[l].shift << "}"
                            << (small ? " small" : "");
    }
  }
#if defined(__AVX512F__) || defined(__AVX2__)
  EXPECT_GT(taken, 100);
  for (const double r : {1e-6, 0.01, 0.7, 3.0}) {
    EXPECT_TRUE(q_lane_fused_plan(quantize_multiplier(r), false, int64_t{1} << 22).ok) << r;
    EXPECT_TRUE(q_lane_fused_plan(quantize_multiplier(r), true, int64_t{1} << 15).ok) << r;
  }
#endif
  const QuantizedMultiplier min{std::numeric_limits<int32_t>::min(), 0};
  EXPECT_FALSE(q_lane_fused_plan(min, false, 1).ok);  // SRDHM's saturating case
}

// Multipliers of exactly 2^30 (a Mul by 1, an Add's larger operand): where
// the plan says exact_shift, x << exact_shift is the scalar helpers' value
// (as is the product form), on inputs up to the bound and at it.
TEST(I2X_SUITE(QFixedpointLanes), FusedPowerOfTwoMultiplierIsExact) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  std::mt19937 rng(17);
  int shifted = 0;
  for (int i = 0; i < 4000; ++i) {
    const bool small = i % 2 == 1;
    const int64_t x_max = int64_t{1} << (rng() % 31);
    const QuantizedMultiplier m{int32_t{1} << 30, static_cast<int32_t>(rng() % 62) - 31};
    const QLaneFusedPlan f = q_lane_fused_plan(m, small, x_max);
    if (!f.ok) continue;
    shifted += f.exact_shift >= 0 ? 1 : 0;
    const QI32Vec x = random_bounded_lanes(&rng, x_max);
    const QI32Vec y = q_vec_multiply_fused(x, f);
    const QI32Vec shifted_x = f.exact_shift >= 0 ? x << f.exact_shift : y;
    for (int l = 0; l < kQLanes; ++l) {
      const int32_t want = small ? multiply_small_by_quantized_multiplier(x[l], m)
                                 : multiply_by_quantized_multiplier(x[l], m);
      ASSERT_EQ(y[l], want) << x[l] << " * {2^30, " << m.shift << "}" << (small ? " small" : "");
      ASSERT_EQ(shifted_x[l], want) << x[l] << " * {2^30, " << m.shift << "}"
                                    << (small ? " small" : "") << " << " << f.exact_shift;
    }
  }
#if defined(__AVX512F__) || defined(__AVX2__)
  EXPECT_GT(shifted, 100);
  EXPECT_EQ(q_lane_fused_plan(QuantizedMultiplier{1 << 30, 1}, false, 1 << 23).exact_shift, 0);
#endif
  // A lane with another multiplier: the product form for all lanes.
  QuantizedMultiplier mixed[kQLanes];
  for (auto& m : mixed) m = {1 << 30, 1};
  mixed[kQLanes - 1] = {(1 << 30) + 1, 1};
  EXPECT_EQ(q_lane_fused_plan(mixed, 1, false, 1 << 15).exact_shift, -1);
}

template <int N>
void check_reduce_each(std::mt19937* rng) {
  QI32Vec v[N];
  for (auto& x : v) {
    for (int l = 0; l < kQLanes; ++l) x[l] = static_cast<int32_t>((*rng)() % 2000001) - 1000000;
  }
  const QI32Vec r = q_vec_reduce_each<N>(v);
  for (int i = 0; i < N; ++i) {
    int32_t want = 0;
    for (int l = 0; l < kQLanes; ++l) want += v[i][l];
    ASSERT_EQ(r[i], want) << "N " << N << " vector " << i;
  }
}

TEST(I2X_SUITE(QFixedpointLanes), ReduceEachSumsEveryVector) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  std::mt19937 rng(16);
  for (int i = 0; i < 100; ++i) {
    check_reduce_each<1>(&rng);
    check_reduce_each<2>(&rng);
    check_reduce_each<4>(&rng);
    if constexpr (kQLanes >= 8) check_reduce_each<8>(&rng);
  }
}

TEST(I2X_SUITE(QFixedpointLanes), StepsMatchTheScalarSteps) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  std::mt19937 rng(12);
  for (int i = 0; i < 20000; ++i) {
    const QuantizedMultiplier m = random_multiplier(&rng, i);
    const QLanePlan p = q_lane_plan(m);
    const QI32Vec x = random_lanes(&rng), y = random_lanes(&rng);
    const QI32Vec shifted = q_vec_left_shift(x, p);
    const QI32Vec high = q_vec_srdhm(x, m.multiplier, p.min_times_min);
    const QI32Vec rounded = q_vec_rounding_shift(x, p);
    const QI32Vec by8 = q_vec_rounding_shift_by<8>(x);
    const QI32Vec sum = q_vec_add_saturated(x, y);
    const QI32Vec s16 = q_vec_saturate<int16_t>(x), s8 = q_vec_saturate<int8_t>(x);
    for (int l = 0; l < kQLanes; ++l) {
      ASSERT_EQ(shifted[l], saturating_left_shift(x[l], p.left)) << x[l] << " << " << p.left;
      ASSERT_EQ(high[l], saturating_rounding_doubling_high_mul(x[l], m.multiplier)) << x[l];
      ASSERT_EQ(rounded[l], rounding_divide_by_pot(x[l], p.right)) << x[l] << " >> " << p.right;
      ASSERT_EQ(by8[l], rounding_divide_by_pot(x[l], 8)) << x[l];
      ASSERT_EQ(sum[l], saturate_symmetric<int32_t>(int64_t{x[l]} + y[l])) << x[l] << " + " << y[l];
      ASSERT_EQ(s16[l], saturate_symmetric<int16_t>(x[l]));
      ASSERT_EQ(s8[l], saturate_symmetric<int8_t>(x[l]));
    }
  }
}

TEST(I2X_SUITE(QFixedpointLanes), BoundHoldsOnTheExtremes) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  std::mt19937 rng(13);
  for (int i = 0; i < 20000; ++i) {
    const QuantizedMultiplier m = random_multiplier(&rng, i);
    const QLanePlan p = q_lane_plan(m);
    for (const int32_t x : {-32768, 32767, -128, 127, 1, -1}) {
      const int64_t limit = x == -32768 || x == 32767 ? 32768 : 128;
      const int64_t y = multiply_by_quantized_multiplier(x, m);
      ASSERT_LE(y < 0 ? -y : y, q_lane_bound(p, limit)) << x;
    }
  }
}

TEST(I2X_SUITE(QFixedpointLanes), LoadsAndStoresWidenAndNarrow) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  // Every int8 / uint8 value and int16 values over the whole range, loaded from
  // every offset of a buffer (the x86 VPMOVSX / VPMOVZX loads are unaligned).
  int8_t a[256 + kQLanes];
  uint8_t c[256 + kQLanes];
  int16_t b[256 + kQLanes];
  for (int i = 0; i < 256 + kQLanes; ++i) {
    a[i] = static_cast<int8_t>(-128 + (i * 37) % 256);
    c[i] = static_cast<uint8_t>((i * 91) % 256);
    b[i] = static_cast<int16_t>(-32768 + (i * 4001) % 65536);
  }
  for (int off = 0; off < 256; ++off) {
    const QI32Vec va = q_vec_load(a + off), vb = q_vec_load(b + off), vc = q_vec_load(c + off);
    int16_t back[kQLanes];
    int8_t back8[kQLanes];
    q_vec_store(back, vb);
    q_vec_store(back8, va);
    for (int i = 0; i < kQLanes; ++i) {
      ASSERT_EQ(va[i], a[off + i]) << off << " " << i;
      ASSERT_EQ(vb[i], b[off + i]) << off << " " << i;
      ASSERT_EQ(vc[i], c[off + i]) << off << " " << i;
      ASSERT_EQ(back[i], b[off + i]);
      ASSERT_EQ(back8[i], a[off + i]);
    }
  }
}

}  // namespace
}  // namespace i2x::kernels
