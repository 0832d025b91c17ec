#include "i2x/kernels/matmul.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "i2x/testing/allocation_counter.h"

namespace i2x::kernels {
namespace {

std::vector<float> reference(int m, int k, int n, const std::vector<float>& a,
                             const std::vector<float>& b) {
  std::vector<float> y(static_cast<size_t>(m * n), 0.0f);
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) {
      double acc = 0;
      for (int p = 0; p < k; ++p) acc += static_cast<double>(a[i * k + p]) * b[p * n + j];
      y[static_cast<size_t>(i * n + j)] = static_cast<float>(acc);
    }
  }
  return y;
}

std::vector<float> ramp(int count, float scale) {
  std::vector<float> v(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i)
    v[static_cast<size_t>(i)] = std::sin(static_cast<float>(i) * scale);
  return v;
}

TEST(MatMul, LargeProductMatchesTheReference) {
  const int m = 300, k = 600, n = 520;  // blocked GEMM, several 256-wide panels in k and n
  const auto a = ramp(m * k, 0.37f);
  const auto b = ramp(k * n, 0.11f);
  std::vector<float> y(static_cast<size_t>(m * n));
  MatMulShape s;
  s.m = m;
  s.k = k;
  s.n = n;
  matmul(s, a.data(), b.data(), y.data());
  const auto expected = reference(m, k, n, a, b);
  for (size_t i = 0; i < y.size(); ++i) ASSERT_NEAR(y[i], expected[i], 1e-4f) << i;
}

TEST(MatMul, BatchBroadcastsTheRightOperand) {
  // a [2, 1, 2] x b [2, 1] (b shared by both batches).
  const float a[4] = {1, 2, 3, 4};
  const float b[2] = {10, 1};
  float y[2];
  MatMulShape s;
  s.batch.rank = 1;
  s.batch.dims[0] = 2;
  s.batch.strides[0][0] = 2;
  s.batch.strides[1][0] = 0;
  s.m = 1;
  s.k = 2;
  s.n = 1;
  matmul(s, a, b, y);
  EXPECT_EQ(y[0], 12);
  EXPECT_EQ(y[1], 34);
}

TEST(MatMul, GemmTransposesScalesAndAddsABroadcastBias) {
  // y = 2 * a^T * b + 0.5 * c, a [2, 2] stored transposed, c [2] per column.
  const float a[4] = {1, 3, 2, 4};  // a^T = [[1, 2], [3, 4]]
  const float b[4] = {1, 0, 0, 1};
  const float c[2] = {10, 20};
  float y[4];
  MatMulShape s;
  s.m = 2;
  s.k = 2;
  s.n = 2;
  s.transpose_a = true;
  s.alpha = 2.0f;
  MatMulEpilogue e;
  e.bias = c;
  e.row_stride = 0;
  e.column_stride = 1;
  e.beta = 0.5f;
  matmul(s, a, b, y, e);
  EXPECT_EQ(y[0], 2 + 5);
  EXPECT_EQ(y[1], 4 + 10);
  EXPECT_EQ(y[2], 6 + 5);
  EXPECT_EQ(y[3], 8 + 10);
}

TEST(MatMul, FusedActivation) {
  const float a[2] = {1, -1};
  const float b[2] = {1, 2};  // [1, 2] x [2, 1]... as [2, 1]: a [2, 1] x b [1, 2]
  float y[4];
  MatMulShape s;
  s.m = 2;
  s.k = 1;
  s.n = 2;
  MatMulEpilogue e;
  e.activation = Activation::kLeakyRelu;
  e.activation_alpha = 0.5f;
  matmul(s, a, b, y, e);
  EXPECT_EQ(y[0], 1);
  EXPECT_EQ(y[1], 2);
  EXPECT_EQ(y[2], -0.5f);
  EXPECT_EQ(y[3], -1.0f);
}

}  // namespace
}  // namespace i2x::kernels

namespace i2x::kernels {
namespace {

TEST(MatMul, ScaledMatrixVectorProductsDoNotAllocate) {
  // Rows of one (a batch of vectors times a matrix, as attention scores are)
  // with a scale: Eigen must see a direct product, or it evaluates the scaled
  // operand into a heap temporary inside run().
  for (const bool transpose_b : {false, true}) {
    const int m = 1, k = 64, n = 96;
    const auto a = ramp(m * k, 0.21f);
    const auto b = ramp(k * n, 0.05f);
    std::vector<float> y(static_cast<size_t>(m * n));
    MatMulShape s;
    s.m = m;
    s.k = k;
    s.n = n;
    s.alpha = 0.125f;
    s.transpose_b = transpose_b;
    uint64_t allocations = 0;
    {
      testing::CountAllocations scope;
      matmul(s, a.data(), b.data(), y.data());
      allocations = scope.count();
    }
    EXPECT_EQ(allocations, 0u) << "transpose_b " << transpose_b;
    // b as stored is [k, n] or, transposed, [n, k]: the reference reads [k, n].
    std::vector<float> b_kn = b;
    if (transpose_b) {
      for (int p = 0; p < k; ++p)
        for (int j = 0; j < n; ++j)
          b_kn[static_cast<size_t>(p * n + j)] = b[static_cast<size_t>(j * k + p)];
    }
    const auto expected = reference(m, k, n, a, b_kn);
    for (size_t i = 0; i < y.size(); ++i) ASSERT_NEAR(y[i], 0.125f * expected[i], 1e-5f) << i;
  }
}

}  // namespace
}  // namespace i2x::kernels

namespace i2x::kernels {
namespace {

// a [batch..., m, k] times a shared b [k, n] (or [n, k]) with a per-column
// bias: matmul against the naive loop, and without a heap allocation.
void check_shared_weight(const MatMulShape& s, int bias, Activation act) {
  int64_t batch = 1;
  for (int d = 0; d < s.batch.rank; ++d) batch *= s.batch.dims[d];
  const int m = static_cast<int>(s.m), k = static_cast<int>(s.k), n = static_cast<int>(s.n);
  const auto a = ramp(static_cast<int>(batch) * m * k, 0.13f);
  const auto b = ramp(k * n, 0.07f);
  const auto c = ramp(m * n, 0.31f);
  MatMulEpilogue e;
  e.activation = act;
  e.activation_alpha = 0.2f;
  if (bias == 1) e.bias = c.data(), e.row_stride = 0, e.column_stride = 1;
  if (bias == 2) e.bias = c.data(), e.row_stride = n, e.column_stride = 1;  // per element
  std::vector<float> y(static_cast<size_t>(batch * m * n));
  uint64_t allocations = 0;
  {
    testing::CountAllocations scope;
    matmul(s, a.data(), b.data(), y.data(), e);
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0u);
  std::vector<float> b_kn = b;
  if (s.transpose_b) {
    for (int p = 0; p < k; ++p)
      for (int j = 0; j < n; ++j)
        b_kn[static_cast<size_t>(p * n + j)] = b[static_cast<size_t>(j * k + p)];
  }
  for (int64_t t = 0; t < batch; ++t) {
    const std::vector<float> at(a.begin() + t * m * k, a.begin() + (t + 1) * m * k);
    const auto expected = reference(m, k, n, at, b_kn);
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < n; ++j) {
        float x = s.alpha * expected[static_cast<size_t>(i * n + j)];
        if (e.bias != nullptr) x += c[static_cast<size_t>(i * e.row_stride + j)];
        if (act == Activation::kRelu) x = x > 0 ? x : 0;
        if (act == Activation::kLeakyRelu) x = x >= 0 ? x : 0.2f * x;
        if (act == Activation::kSigmoid) x = 1.0f / (1.0f + std::exp(-x));
        ASSERT_NEAR(y[static_cast<size_t>((t * m + i) * n + j)], x, 2e-4f)
            << "batch " << t << " at " << i << ", " << j << " m " << m << " k " << k << " n " << n
            << " bias " << bias;
      }
    }
  }
}

MatMulShape shared_weight(std::vector<int64_t> batch, int64_t m, int64_t k, int64_t n) {
  MatMulShape s;
  s.batch.rank = static_cast<int>(batch.size());
  int64_t stride = m * k;
  for (int d = s.batch.rank - 1; d >= 0; --d) {
    s.batch.dims[d] = batch[static_cast<size_t>(d)];
    s.batch.strides[0][d] = stride;
    stride *= batch[static_cast<size_t>(d)];
  }
  s.m = m;
  s.k = k;
  s.n = n;
  return s;
}

TEST(MatMul, BatchesOverASharedWeightFoldIntoOneProduct) {
  for (int bias : {0, 1, 2}) {
    for (Activation act :
         {Activation::kNone, Activation::kRelu, Activation::kLeakyRelu, Activation::kSigmoid}) {
      check_shared_weight(shared_weight({37}, 6, 64, 64), bias, act);
      check_shared_weight(shared_weight({3, 5}, 7, 9, 100), bias, act);
      check_shared_weight(shared_weight({2, 1, 3}, 1, 64, 48), bias, act);
      check_shared_weight(shared_weight({4}, 6, 64, 1), bias, act);  // n below a vector
    }
  }
}

TEST(MatMul, APartlyContiguousBatchFoldsOnlyItsInnerDimensions) {
  // a [2, 3, m, k] read as the first two of [2, 4, m, k]: dimension 0 is strided.
  MatMulShape s = shared_weight({2, 3}, 5, 8, 32);
  s.batch.strides[0][0] = 4 * 5 * 8;
  const auto a = ramp(2 * 4 * 5 * 8, 0.17f);
  const auto b = ramp(8 * 32, 0.05f);
  std::vector<float> y(2 * 3 * 5 * 32);
  matmul(s, a.data(), b.data(), y.data());
  for (int t = 0; t < 2; ++t) {
    for (int u = 0; u < 3; ++u) {
      const auto first = a.begin() + (t * 4 + u) * 40;
      const auto expected = reference(5, 8, 32, std::vector<float>(first, first + 40), b);
      for (int i = 0; i < 5 * 32; ++i) {
        ASSERT_NEAR(y[static_cast<size_t>((t * 3 + u) * 160 + i)], expected[static_cast<size_t>(i)],
                    1e-5f);
      }
    }
  }
}

TEST(MatMul, TransposedWeightsInPanelsDoNotAllocate) {
  // Gemm's [n, k] weights: transposed on the stack, in several panels when k is deep.
  for (int64_t k : {2, 64, 300, 1500}) {
    for (int64_t n : {16, 64, 100}) {
      MatMulShape s = shared_weight({}, 37, k, n);
      s.transpose_b = true;
      s.alpha = 0.5f;
      check_shared_weight(s, 1, Activation::kNone);
    }
  }
}

}  // namespace
}  // namespace i2x::kernels
