// q_softmax_row_once against the reference q_softmax_row: the same bytes on
// seeded random rows (lengths 1 to past kQSoftmaxRowOnceMax, strides, in
// place), masks all off / all on / random, extreme logits and scales.
#include "i2x/kernels/q_softmax_vec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "build_isa_for_test.h"

namespace i2x::kernels {
namespace {

template <class T>
void check_many(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int32_t> any(std::numeric_limits<T>::min(),
                                             std::numeric_limits<T>::max());
  for (int i = 0; i < 2000; ++i) {
    const int64_t n = i == 0 ? kQSoftmaxRowOnceMax + 5 : static_cast<int64_t>(rng() % 60 + 1);
    const int64_t xs = static_cast<int64_t>(rng() % 3 + 1),
                  ks = static_cast<int64_t>(rng() % 2 + 1);
    std::vector<T> x(static_cast<size_t>(n * xs));
    for (auto& v : x) {
      v = rng() % 8 == 0
              ? (rng() % 2 ? std::numeric_limits<T>::min() : std::numeric_limits<T>::max())
              : static_cast<T>(any(rng));
    }
    std::vector<uint8_t> keep(static_cast<size_t>(n * ks));
    const uint32_t mode = rng() % 4;
    for (auto& k : keep) k = mode == 0 ? 0 : (mode == 1 ? 1 : static_cast<uint8_t>(rng() % 2 * 5));
    const uint8_t* kp = rng() % 5 == 0 ? nullptr : keep.data();
    QSoftmax p = q_softmax_params(std::exp2(std::uniform_real_distribution<double>(-16, 2)(rng)));
    if (rng() % 4 == 0)
      p.to_arg = {static_cast<int32_t>(rng()), static_cast<int32_t>(rng() % 40) - 25};
    std::vector<int16_t> want(static_cast<size_t>(n * xs), 1), got = want;
    q_softmax_row(n, x.data(), xs, kp, ks, p, want.data(), xs);
    q_softmax_row_once(n, x.data(), xs, kp, ks, p, got.data(), xs);
    ASSERT_EQ(got, want) << "case " << i << " n " << n;
    if constexpr (std::is_same_v<T, int16_t>) {  // in place
      std::vector<int16_t> inplace(x.begin(), x.end());
      q_softmax_row_once(n, inplace.data(), xs, kp, ks, p, inplace.data(), xs);
      for (int64_t j = 0; j < n; ++j) ASSERT_EQ(inplace[j * xs], want[j * xs]) << "in place " << i;
    }
  }
}

template <int H>
void check_interleaved(uint32_t seed) {
  std::mt19937 rng(seed);
  for (int i = 0; i < 500; ++i) {
    const int64_t keys = static_cast<int64_t>(rng() % 40);
    std::vector<int16_t> w(static_cast<size_t>(keys * H + kQLanes));
    for (auto& v : w) {
      v = rng() % 8 == 0 ? (rng() % 2 ? -32768 : 32767) : static_cast<int16_t>(rng());
    }
    std::vector<uint8_t> keep(static_cast<size_t>(keys) + 1);
    const uint32_t mode = rng() % 4;
    for (auto& k : keep) k = mode == 0 ? 0 : (mode == 1 ? 1 : static_cast<uint8_t>(rng() % 2 * 3));
    QSoftmax p = q_softmax_params(std::exp2(std::uniform_real_distribution<double>(-16, 2)(rng)));
    if (rng() % 4 == 0)
      p.to_arg = {static_cast<int32_t>(rng()), static_cast<int32_t>(rng() % 40) - 25};
    std::vector<int16_t> want = w, got = w;
    for (int h = 0; h < H; ++h)
      q_softmax_row(keys, want.data() + h, H, keep.data(), 1, p, want.data() + h, H);
    q_softmax_rows_interleaved<H>(keys, got.data(), keep.data(), p);
    for (int64_t j = 0; j < keys * H; ++j)
      ASSERT_EQ(got[j], want[j]) << "case " << i << " at " << j;
  }
}

// The lanes' exp (table lookups by permutes, gathers or lane loads) is the scalar one at every
// argument, the ends of the range and past them included.
TEST(I2X_SUITE(QSoftmaxVec), LaneExpIsTheScalarOneEverywhere) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  for (int32_t t0 = -64; t0 < 65536 + 64; t0 += kQLanes) {
    QI32Vec t;
    for (int i = 0; i < kQLanes; ++i) t[i] = t0 + i;
    if (t0 == -64) t[1] = std::numeric_limits<int32_t>::min();
    if (t0 == -64) t[2] = std::numeric_limits<int32_t>::max();
    const QI32Vec got = q_vec_exp_neg_q4_12(t);
    for (int i = 0; i < kQLanes; ++i) ASSERT_EQ(got[i], q_exp_neg_q4_12(t[i])) << t[i];
  }
}

TEST(I2X_SUITE(QSoftmaxVec), InterleavedRowsMatchTheReference) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  check_interleaved<1>(3);
  check_interleaved<2>(4);
  check_interleaved<4>(5);
}

TEST(I2X_SUITE(QSoftmaxVec), RowOnceMatchesTheReference) {
  I2X_SKIP_WITHOUT_BUILD_ISA();
  check_many<int16_t>(1);
  check_many<int8_t>(2);
}

}  // namespace
}  // namespace i2x::kernels
