#include "i2x/kernels/matmul.h"

// Eigen's blocked GEMM packs operand panels into scratch it takes from the
// stack below this limit and from the heap above it. With the cache sizes
// set below, panels stay under 256 KiB each, so the limit keeps every
// product on the stack: run() never reaches malloc (a test counts). The
// calling thread needs about 1 MiB of stack for it (Linux gives 8 MiB).
#define EIGEN_STACK_ALLOCATION_LIMIT (1024 * 1024)

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "i2x/kernels/f32_gemm.h"

namespace i2x::kernels {
namespace {

using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstMap = Eigen::Map<const RowMajor>;
using Map = Eigen::Map<RowMajor>;

void apply_bias(const MatMulEpilogue& e, int64_t m, int64_t n, float* y) {
  if (e.bias == nullptr) return;
  for (int64_t i = 0; i < m; ++i) {
    for (int64_t j = 0; j < n; ++j) {
      y[i * n + j] += e.beta * e.bias[i * e.row_stride + j * e.column_stride];
    }
  }
}

void apply_activation(const MatMulEpilogue& e, int64_t count, float* y) {
  switch (e.activation) {
    case Activation::kNone:
      return;
    case Activation::kRelu:
      for (int64_t i = 0; i < count; ++i) y[i] = y[i] > 0.0f ? y[i] : 0.0f;
      return;
    case Activation::kLeakyRelu:
      for (int64_t i = 0; i < count; ++i) y[i] = y[i] >= 0.0f ? y[i] : y[i] * e.activation_alpha;
      return;
    case Activation::kSigmoid:
      for (int64_t i = 0; i < count; ++i) y[i] = 1.0f / (1.0f + std::exp(-y[i]));
      return;
    case Activation::kTanh:
      for (int64_t i = 0; i < count; ++i) y[i] = std::tanh(y[i]);
      return;
  }
}

// Products are cut into panels of at most kPanel columns and kPanel depth
// so Eigen's packing scratch has a bound however large the layer (see the
// stack limit above). .noalias() keeps Eigen from evaluating the product
// into a heap temporary.
constexpr Eigen::Index kPanel = 256;

template <class Lhs, class Rhs>
void blocked_product(const Lhs& lhs, const Rhs& rhs, float alpha, Map& out) {
  const Eigen::Index k = lhs.cols();
  const Eigen::Index n = rhs.cols();
  for (Eigen::Index j = 0; j < n; j += kPanel) {
    const Eigen::Index nc = std::min(kPanel, n - j);
    auto columns = out.middleCols(j, nc);
    for (Eigen::Index p = 0; p < k; p += kPanel) {
      const Eigen::Index kc = std::min(kPanel, k - p);
      // No scalar inside the product: Eigen would fold it into the lhs, and a
      // matrix-vector product with an expression lhs evaluates into a heap
      // temporary. Scaling the panel afterwards keeps every product direct.
      if (p == 0) {
        columns.noalias() = lhs.middleCols(p, kc) * rhs.block(p, j, kc, nc);
      } else {
        columns.noalias() += lhs.middleCols(p, kc) * rhs.block(p, j, kc, nc);
      }
    }
    if (alpha != 1.0f) columns *= alpha;
  }
}

void eigen_product(const MatMulShape& s, const float* a, const float* b, float* y) {
  Map out(y, s.m, s.n);
  const int64_t a_rows = s.transpose_a ? s.k : s.m;
  const int64_t a_cols = s.transpose_a ? s.m : s.k;
  const int64_t b_rows = s.transpose_b ? s.n : s.k;
  const int64_t b_cols = s.transpose_b ? s.k : s.n;
  ConstMap lhs(a, a_rows, a_cols);
  ConstMap rhs(b, b_rows, b_cols);
  if (!s.transpose_a && !s.transpose_b) {
    blocked_product(lhs, rhs, s.alpha, out);
  } else if (s.transpose_a && !s.transpose_b) {
    blocked_product(lhs.transpose(), rhs, s.alpha, out);
  } else if (!s.transpose_a && s.transpose_b) {
    blocked_product(lhs, rhs.transpose(), s.alpha, out);
  } else {
    blocked_product(lhs.transpose(), rhs.transpose(), s.alpha, out);
  }
}

// B^T panels for f32_gemm, on the stack: columns of the [N, K] operand are
// copied to a [K, columns] row-major block, whole vectors at a time.
constexpr int64_t kTransposeScratch = 16 * 1024;  // floats (64 KiB)

int64_t transposed_columns(int64_t k) {
  const int64_t lanes = simd::kF32Lanes;
  return std::min<int64_t>(kTransposeScratch / std::max<int64_t>(k, 1) / lanes * lanes, 1024);
}

// y = act(alpha * a * b^T + beta * bias) for b [n, k]: f32_gemm over
// transposed column panels of b, the bias offset to each panel's columns.
__attribute__((noinline)) void gemm_transposed_b(const MatMulShape& s, const float* a,
                                                 const float* b, float* y,
                                                 const MatMulEpilogue& e) {
  alignas(64) float scratch[kTransposeScratch];
  const int64_t panel = transposed_columns(s.k);
  for (int64_t j = 0; j < s.n; j += panel) {
    const int64_t columns = std::min(panel, s.n - j);
    for (int64_t c = 0; c < columns; ++c) {
      const float* row = b + (j + c) * s.k;
      for (int64_t p = 0; p < s.k; ++p) scratch[p * columns + c] = row[p];
    }
    MatMulEpilogue panel_epilogue = e;
    if (e.bias != nullptr) panel_epilogue.bias = e.bias + j * e.column_stride;
    f32_gemm(s.m, columns, s.k, a, s.k, scratch, columns, y + j, s.n, s.alpha, panel_epilogue);
  }
}

// Which kernel computes one product (with the bias and activation).
enum class Path { kEigen, kDirect, kDirectTransposedB };

Path choose_path(const MatMulShape& s, const MatMulEpilogue& e) {
  if (s.transpose_a || s.k == 0) return Path::kEigen;
  const bool fused_bias = e.bias == nullptr || e.column_stride == 0 || e.column_stride == 1;
  if (!fused_bias || s.n < simd::kF32Lanes) return Path::kEigen;
  if (!s.transpose_b) return f32_gemm_fits(s.k, s.n) ? Path::kDirect : Path::kEigen;
  // b^T costs k * n copies: worth it once a few rows share it.
  const bool panels = transposed_columns(s.k) >= simd::kF32Lanes;
  return panels && s.m >= 4 ? Path::kDirectTransposedB : Path::kEigen;
}

void product(const MatMulShape& s, Path path, const float* a, const float* b, float* y,
             const MatMulEpilogue& e) {
  // Sigmoid and tanh are not fused into f32_gemm's store: applied after.
  MatMulEpilogue fused = e;
  const bool late_activation =
      e.activation == Activation::kSigmoid || e.activation == Activation::kTanh;
  if (late_activation) fused.activation = Activation::kNone;
  switch (path) {
    case Path::kDirect:
      f32_gemm(s.m, s.n, s.k, a, s.k, b, s.n, y, s.n, s.alpha, fused);
      break;
    case Path::kDirectTransposedB:
      gemm_transposed_b(s, a, b, y, fused);
      break;
    case Path::kEigen:
      if (s.k == 0) {
        for (int64_t j = 0; j < s.m * s.n; ++j) y[j] = 0.0f;
      } else {
        eigen_product(s, a, b, y);
      }
      apply_bias(e, s.m, s.n, y);
      apply_activation(e, s.m * s.n, y);
      return;
  }
  if (late_activation) apply_activation(e, s.m * s.n, y);
}

// Folds trailing batch dimensions into the rows of one product where that
// is the same arithmetic: a walks them contiguously (one [m, k] after
// another, not transposed), b is shared (stride 0) and the bias is the same
// for every row. y is contiguous, so its rows follow along.
MatMulShape fold_batch_into_rows(const MatMulShape& s, const MatMulEpilogue& e) {
  MatMulShape f = s;
  if (s.transpose_a || (e.bias != nullptr && e.row_stride != 0)) return f;
  while (f.batch.rank > 0) {
    const int d = f.batch.rank - 1;
    if (f.batch.strides[1][d] != 0 || f.batch.strides[0][d] != f.m * f.k) break;
    f.m *= f.batch.dims[d];
    f.batch.dims[d] = 0;
    f.batch.strides[0][d] = 0;
    f.batch.strides[2][d] = 0;
    --f.batch.rank;
  }
  return f;
}

}  // namespace

void matmul(const MatMulShape& shape, const float* a, const float* b, float* y,
            const MatMulEpilogue& epilogue) {
  const MatMulShape s = fold_batch_into_rows(shape, epilogue);
  const int64_t out_size = s.m * s.n;
  if (out_size == 0) return;
  const Path path = choose_path(s, epilogue);
  float* out = y;
  for_each_row<2>(s.batch, [&](const int64_t* row) {
    // The batch's last dimension is walked here; for_each_row walks the rest.
    const int64_t count = s.batch.rank == 0 ? 1 : s.batch.dims[s.batch.rank - 1];
    for (int64_t i = 0; i < count; ++i) {
      const float* pa = a + row[0] + i * inner_stride(s.batch, 0);
      const float* pb = b + row[1] + i * inner_stride(s.batch, 1);
      product(s, path, pa, pb, out, epilogue);
      out += out_size;
    }
  });
}

}  // namespace i2x::kernels
