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

namespace i2x::kernels {
namespace {

using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstMap = Eigen::Map<const RowMajor>;
using Map = Eigen::Map<RowMajor>;

void apply_epilogue(const MatMulEpilogue& e, int64_t m, int64_t n, float* y) {
  if (e.bias != nullptr) {
    for (int64_t i = 0; i < m; ++i) {
      for (int64_t j = 0; j < n; ++j) {
        y[i * n + j] += e.beta * e.bias[i * e.row_stride + j * e.column_stride];
      }
    }
  }
  const int64_t count = m * n;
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

void product(const MatMulShape& s, const float* a, const float* b, float* y) {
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

}  // namespace

void matmul(const MatMulShape& s, const float* a, const float* b, float* y,
            const MatMulEpilogue& epilogue) {
  const int64_t out_size = s.m * s.n;
  if (out_size == 0) return;
  float* out = y;
  for_each_row<2>(s.batch, [&](const int64_t* row) {
    // The batch's last dimension is walked here; for_each_row walks the rest.
    const int64_t count = s.batch.rank == 0 ? 1 : s.batch.dims[s.batch.rank - 1];
    for (int64_t i = 0; i < count; ++i) {
      const float* pa = a + row[0] + i * inner_stride(s.batch, 0);
      const float* pb = b + row[1] + i * inner_stride(s.batch, 1);
      if (s.k == 0) {
        for (int64_t j = 0; j < out_size; ++j) out[j] = 0.0f;
      } else {
        product(s, pa, pb, out);
      }
      apply_epilogue(epilogue, s.m, s.n, out);
      out += out_size;
    }
  });
}

}  // namespace i2x::kernels
