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
