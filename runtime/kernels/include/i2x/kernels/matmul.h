// Matrix products through Eigen over caller-owned memory, with an optional
// fused bias and activation (the generator's MatMul/Gemm + Add + activation).
#pragma once

#include <cstdint>

#include "i2x/kernels/shape.h"

namespace i2x::kernels {

enum class Activation { kNone, kRelu, kLeakyRelu, kSigmoid, kTanh };

// Batched row-major y[b] = act(a[b] * b[b] + bias): a is [m, k] (or [k, m]
// when transpose_a), b is [k, n] (or [n, k] when transpose_b). The batch walk
// `batch` carries a's offsets in stride slot 0 and b's in slot 1 (0 where
// broadcast); y is contiguous [batch..., m, n].
struct MatMulShape {
  BroadcastShape batch;  // rank 0: a single product
  int64_t m = 0;
  int64_t k = 0;
  int64_t n = 0;
  bool transpose_a = false;
  bool transpose_b = false;
  float alpha = 1.0f;  // scales a * b
};

// The bias C of Gemm or a fused Add: element (i, j) is read at
// bias[i * row_stride + j * column_stride] and scaled by beta.
struct MatMulEpilogue {
  const float* bias = nullptr;
  int64_t row_stride = 0;
  int64_t column_stride = 0;
  float beta = 1.0f;
  Activation activation = Activation::kNone;
  float activation_alpha = 0.01f;
};

void matmul(const MatMulShape& shape, const float* a, const float* b, float* y,
            const MatMulEpilogue& epilogue = {});

}  // namespace i2x::kernels
