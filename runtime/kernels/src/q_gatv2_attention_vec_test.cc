// q_gatv2_attention_vec against the scalar reference q_gatv2_attention: the
// same output bytes and the same count of out-of-range indices on seeded
// random shapes (keys 0 to past kQGatv2MaxKeys, heads whose width is not a
// multiple of the lanes, D not a multiple of the lanes), strides, gathers
// with out-of-range indices (rows shared by the queries or one per query, as
// the spatial attention's neighbour modes, for keys and values), masks all off / all on / random /
// per query with fully masked queries, with and
// without bias, one or two key and value sources, extreme values (-128,
// -32768) and multipliers both realistic and arbitrary (including those for
// which the int32 sum cannot be proven and the reference runs).
#include "i2x/kernels/q_gatv2_attention_vec.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "build_isa_for_test.h"

namespace i2x::kernels {
namespace {

template <class T>
T random_value(std::mt19937* rng) {
  std::uniform_int_distribution<int32_t> any(std::numeric_limits<T>::min(),
                                             std::numeric_limits<T>::max());
  const int32_t kind = static_cast<int32_t>((*rng)() % 8);
  if (kind == 0) return std::numeric_limits<T>::min();
  if (kind == 1) return static_cast<T>(kQMax<T>);
  if (kind == 2) return static_cast<T>(-kQMax<T>);
  return static_cast<T>(any(*rng));
}

template <class T>
std::vector<T> random_values(std::mt19937* rng, int64_t n) {
  std::vector<T> v(static_cast<size_t>(n));
  for (auto& x : v) x = random_value<T>(rng);
  return v;
}

// A multiplier of a real between 2^-12 and 2^12 (what quant/ makes), or at
// random any multiplier and shift the struct can hold.
QuantizedMultiplier random_multiplier(std::mt19937* rng, bool wild) {
  if (wild && (*rng)() % 3 == 0) {
    std::uniform_int_distribution<int32_t> shift(-31, 30);
    return {static_cast<int32_t>((*rng)()), shift(*rng)};
  }
  std::uniform_real_distribution<double> exponent(-12.0, 12.0);
  const double sign = (*rng)() % 5 == 0 ? -1.0 : 1.0;
  return quantize_multiplier(sign * std::exp2(exponent(*rng)));
}

template <int D, int H, class TQ, class TK, class TV, class TO>
void check_random_case(std::mt19937* rng, int64_t keys, bool wild) {
  std::uniform_int_distribution<int64_t> small(1, 3);
  const int64_t batch = small(*rng), queries = small(*rng), rows = 4;
  const int64_t stored_keys = keys < 1 ? 1 : keys;
  QGatv2Shape s;
  s.batch = batch;
  s.queries = queries;
  s.keys = keys;
  s.query_stride[0] = queries * D;
  s.query_stride[1] = D;
  const std::vector<TQ> query = random_values<TQ>(rng, batch * queries * D);

  // Source 0 gathered by an index with out-of-range entries, source 1 by strides.
  const std::vector<TK> key_table = random_values<TK>(rng, rows * D);
  // Edge keys per query (the key terms cannot be shared) or per batch row.
  const bool per_query = (*rng)() % 3 == 0;
  const std::vector<TK> key_edge = random_values<TK>(rng, batch * queries * stored_keys * D);
  const std::vector<TV> value_table = random_values<TV>(rng, rows * D);
  const std::vector<TV> value_edge = random_values<TV>(rng, batch * stored_keys * D);
  std::vector<int64_t> index(static_cast<size_t>(batch * stored_keys));
  std::uniform_int_distribution<int64_t> pick(-rows - 2, rows + 2);
  for (auto& i : index) i = pick(*rng);
  QGatv2Operands<TK, TV> ops;
  ops.key_count = static_cast<int>(small(*rng) % 2 + 1);
  ops.value_count = static_cast<int>(small(*rng) % 2 + 1);
  ops.key[0] = {key_table.data(), index.data(), rows, D, {0, 0, 0}, {stored_keys, 0, 1}};
  // Or the spatial layout: the gathered row is the neighbour's row of this
  // query (mode), [rows, queries, D] selected by the index, so the key terms
  // depend on the query.
  const std::vector<TK> key_modes = random_values<TK>(rng, rows * queries * D);
  const bool per_mode = (*rng)() % 3 == 0;
  if (per_mode) {
    ops.key[0] = {key_modes.data(), index.data(), rows,
                  queries * D,      {0, D, 0},    {stored_keys, 0, 1}};
  }
  ops.key[1] = {key_edge.data(), nullptr, 0, 0, {queries * stored_keys * D, 0, D}, {0, 0, 0}};
  if (per_query) ops.key[1].stride[1] = stored_keys * D;
  ops.value[0] = {value_table.data(), index.data(), rows, D, {0, 0, 0}, {stored_keys, 0, 1}};
  // Or one row for every key: a constant, or gathered once per batch row.
  // Or, as the spatial attention, the neighbour's row of this query (mode):
  // the value rows differ between queries (no output of a fully masked
  // query can be shared within a batch row).
  const std::vector<TV> value_modes = random_values<TV>(rng, rows * queries * D);
  const uint32_t value_kind = (*rng)() % 5;
  if (value_kind == 0) ops.value[0] = {value_table.data(), nullptr, 0, 0, {0, 0, 0}, {0, 0, 0}};
  if (value_kind == 1) ops.value[0].index_stride[2] = 0;
  if (value_kind == 2) {
    ops.value[0] = {value_modes.data(), index.data(), rows,
                    queries * D,        {0, D, 0},    {stored_keys, 0, 1}};
  }
  ops.value[1] = {value_edge.data(), nullptr, 0, 0, {stored_keys * D, 0, D}, {0, 0, 0}};

  // A mask per batch row, or per query (some queries with every key masked).
  std::vector<uint8_t> mask(static_cast<size_t>(batch * queries * stored_keys));
  const uint32_t mask_kind = (*rng)() % 5;  // 0: all off, 1: all on, 4: per query, else random
  for (auto& m : mask) m = mask_kind == 0 ? 0 : (mask_kind == 1 ? 1 : ((*rng)() % 3 != 0) * 7);
  s.mask_stride[0] = stored_keys;
  s.mask_stride[2] = 1;
  if (mask_kind == 4) {
    s.mask_stride[0] = queries * stored_keys;
    s.mask_stride[1] = stored_keys;
    for (int64_t r = 0; r < batch * queries; ++r) {
      if ((*rng)() % 2 == 0) std::fill_n(mask.begin() + r * stored_keys, stored_keys, 0);
    }
  }
  const bool with_mask = (*rng)() % 4 != 0;
  std::vector<int16_t> bias = random_values<int16_t>(rng, batch * stored_keys * H);
  s.bias_stride[0] = stored_keys * H;
  s.bias_stride[2] = H;
  s.bias_stride[3] = 1;
  // Or one bias for every head (the modal attention's), chosen without a draw from rng so
  // the other cases stay as they were.
  if ((keys + batch + queries) % 3 == 0) s.bias_stride[3] = 0;
  const bool with_bias = (*rng)() % 2 == 0;

  const std::vector<int8_t> weight = random_values<int8_t>(rng, D * H);
  std::vector<QuantizedMultiplier> score(H);
  for (auto& m : score) m = random_multiplier(rng, wild);
  QGatv2Params p;
  p.query_to_wide = random_multiplier(rng, wild);
  p.key_to_wide[0] = random_multiplier(rng, wild);
  p.key_to_wide[1] = random_multiplier(rng, wild);
  p.alpha = (*rng)() % 2 == 0 ? quantize_multiplier(0.2) : random_multiplier(rng, wild);
  p.score_requant = score.data();
  p.softmax = q_softmax_params(std::exp2(std::uniform_real_distribution<double>(-14, 0)(*rng)));
  p.value_to_wide[0] = random_multiplier(rng, wild);
  p.value_to_wide[1] = random_multiplier(rng, wild);

  // The key sources' wide terms precomputed (QGatv2Rows::wide, which the reference ignores):
  // none, source 0's (the spatial attention's neighbour rows per mode) or both.
  const uint32_t wide_kind = (*rng)() % 3;
  std::vector<int32_t> wide0(per_mode ? key_modes.size() : key_table.size());
  std::vector<int32_t> wide1(key_edge.size());
  if (wide_kind >= 1) {
    const std::vector<TK>& k0 = per_mode ? key_modes : key_table;
    q_gatv2_widen_keys_vec(static_cast<int64_t>(k0.size()), k0.data(), p.key_to_wide[0],
                           wide0.data());
    ops.key[0].wide = wide0.data();
  }
  if (wide_kind == 2) {
    q_gatv2_widen_keys_vec(static_cast<int64_t>(key_edge.size()), key_edge.data(), p.key_to_wide[1],
                           wide1.data());
    ops.key[1].wide = wide1.data();
  }

  const int64_t n = batch * queries * D;
  std::vector<TO> want(static_cast<size_t>(n), TO{1}), got(static_cast<size_t>(n), TO{2});
  const uint8_t* m = with_mask ? mask.data() : nullptr;
  const int16_t* bb = with_bias ? bias.data() : nullptr;
  const int64_t bad_want =
      q_gatv2_attention<D, H>(s, query.data(), ops, weight.data(), m, bb, p, want.data());
  const int64_t bad_got =
      q_gatv2_attention_vec<D, H>(s, query.data(), ops, weight.data(), m, bb, p, got.data());
  ASSERT_EQ(bad_got, bad_want);
  ASSERT_EQ(got, want) << "D " << D << " H " << H << " keys " << keys << " batch " << batch
                       << " queries " << queries << " wild " << wild << " per query " << per_query
                       << " per mode " << per_mode << " wide " << wide_kind << " mask " << mask_kind
                       << " values " << value_kind << " bias heads " << s.bias_stride[3];
}

template <int D, int H, class TQ, class TK, class TV, class TO>
void check_many(uint32_t seed, int cases) {
  std::mt19937 rng(seed);
  for (int i = 0; i < cases; ++i) {
    // 0, past the most, 1, the most, odd counts, then at random.
    constexpr int64_t kFirst[] = {0, kQGatv2MaxKeys + 3, 1, kQGatv2MaxKeys, 7, 17};
    const int64_t keys = i < 6 ? kFirst[i] : static_cast<int64_t>(rng() % 41);
    check_random_case<D, H, TQ, TK, TV, TO>(&rng, keys, i % 2 == 1);
  }
}

// The fused LeakyReLU + narrowing of the wide sums (one 64-bit product per lane where the
// plan allows it) against the reference's three steps, on every kind of int32 lane and on
// random multipliers (those the plan refuses are skipped; the whole-kernel tests cover them).
TEST(I2X_SUITE(QGatv2AttentionVec), FusedLeakyNarrowingMatchesTheSteps) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
#if defined(__AVX512F__)
  std::mt19937 rng(11);
  int fused = 0;
  for (int i = 0; i < 3000; ++i) {
    const QuantizedMultiplier m =
        i % 4 == 0 ? quantize_multiplier(0.2) : random_multiplier(&rng, i % 2 == 0);
    const QLanePlan plan = q_lane_plan(m);
    // The kernel's bound on |w| (here from the lanes' own range, one per case).
    const int64_t bound = int64_t{1} << (rng() % 32);
    const detail::QGatv2LeakyZ z =
        detail::q_gatv2_leaky_z_plan(plan, q_lane_unsaturated(plan, -bound, bound));
    if (!z.fused) continue;
    ++fused;
    QI32Vec w;
    for (int l = 0; l < kQLanes; ++l) {
      const auto any = static_cast<int64_t>(rng() % (2 * static_cast<uint64_t>(bound) + 1));
      const int64_t v = l == 0 ? -bound : (l == 1 ? bound : (l == 2 ? -1 : any - bound));
      w[l] = static_cast<int32_t>(v > INT32_MAX ? INT32_MAX : v);
    }
    const QI32Vec got = q_vec_saturate<int16_t>(detail::q_gatv2_leaky_z(w, z));
    for (int l = 0; l < kQLanes; ++l) {
      const int32_t a = w[l] < 0 ? multiply_by_quantized_multiplier(w[l], m) : w[l];
      const int16_t want = saturate_symmetric<int16_t>(rounding_divide_by_pot(a, 8));
      ASSERT_EQ(got[l], want) << w[l] << " multiplier " << m.multiplier << " shift " << m.shift;
    }
  }
  EXPECT_GT(fused, 500);
#else
  GTEST_SKIP() << "the fused form is AVX-512's";
#endif
}

// The precomputed wide terms are the scalar multiply of every element, extremes and tails too.
TEST(I2X_SUITE(QGatv2AttentionVec), WidenedKeysAreTheScalarMultiply) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  std::mt19937 rng(12);
  for (int i = 0; i < 200; ++i) {
    const QuantizedMultiplier m = random_multiplier(&rng, i % 2 == 0);
    const int64_t n = static_cast<int64_t>(rng() % 100);
    const std::vector<int8_t> x8 = random_values<int8_t>(&rng, n);
    const std::vector<int16_t> x16 = random_values<int16_t>(&rng, n);
    std::vector<int32_t> got8(static_cast<size_t>(n)), got16(static_cast<size_t>(n));
    q_gatv2_widen_keys_vec(n, x8.data(), m, got8.data());
    q_gatv2_widen_keys_vec(n, x16.data(), m, got16.data());
    for (size_t j = 0; j < static_cast<size_t>(n); ++j) {
      ASSERT_EQ(got8[j], multiply_by_quantized_multiplier(x8[j], m)) << x8[j];
      ASSERT_EQ(got16[j], multiply_by_quantized_multiplier(x16[j], m)) << x16[j];
    }
  }
}

TEST(I2X_SUITE(QGatv2AttentionVec), MatchesTheReferenceInt8) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  check_many<64, 4, int8_t, int8_t, int8_t, int8_t>(1, 60);
  check_many<64, 4, int8_t, int8_t, int16_t, int16_t>(2, 60);
}

TEST(I2X_SUITE(QGatv2AttentionVec), MatchesTheReferenceInt16) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  check_many<64, 4, int16_t, int16_t, int16_t, int16_t>(3, 60);
  check_many<64, 4, int8_t, int16_t, int16_t, int8_t>(4, 60);
}

TEST(I2X_SUITE(QGatv2AttentionVec), MatchesTheReferenceOtherWidths) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  check_many<32, 2, int16_t, int8_t, int8_t, int16_t>(5, 40);
  check_many<16, 1, int8_t, int8_t, int16_t, int8_t>(6, 40);
  check_many<48, 8, int16_t, int16_t, int8_t, int8_t>(7, 40);   // heads of 6: lane by lane
  check_many<12, 3, int8_t, int16_t, int16_t, int16_t>(8, 40);  // D below the wide lanes
}

}  // namespace
}  // namespace i2x::kernels
