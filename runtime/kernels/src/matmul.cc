#include "i2x/kernels/matmul.h"

#include <Eigen/Core>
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

// .noalias() keeps Eigen from evaluating the product into a heap temporary.
void product(const MatMulShape& s, const float* a, const float* b, float* y) {
  Map out(y, s.m, s.n);
  const int64_t a_rows = s.transpose_a ? s.k : s.m;
  const int64_t a_cols = s.transpose_a ? s.m : s.k;
  const int64_t b_rows = s.transpose_b ? s.n : s.k;
  const int64_t b_cols = s.transpose_b ? s.k : s.n;
  ConstMap lhs(a, a_rows, a_cols);
  ConstMap rhs(b, b_rows, b_cols);
  if (!s.transpose_a && !s.transpose_b) {
    out.noalias() = s.alpha * (lhs * rhs);
  } else if (s.transpose_a && !s.transpose_b) {
    out.noalias() = s.alpha * (lhs.transpose() * rhs);
  } else if (!s.transpose_a && s.transpose_b) {
    out.noalias() = s.alpha * (lhs * rhs.transpose());
  } else {
    out.noalias() = s.alpha * (lhs.transpose() * rhs.transpose());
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
