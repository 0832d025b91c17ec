// Data movement: a strided gather into a contiguous output (Transpose, Slice,
// Expand, Tile all become one) and the placement of one Concat operand.
#pragma once

#include <cstdint>
#include <cstring>

#include "i2x/kernels/shape.h"

namespace i2x::kernels {

// y[i...] = x[offset + sum(i_d * strides[0][d])], y contiguous over s.dims.
// Strides may be negative (Slice with negative steps) or zero (Expand).
template <class T>
void strided_copy(const BroadcastShape& s, int64_t offset, const T* x, T* y) {
  const int64_t n = inner_dim(s);
  const int64_t stride = inner_stride(s, 0);
  T* out = y;
  for_each_row<1>(s, [&](const int64_t* off) {
    const T* in = x + offset + off[0];
    if (stride == 1) {
      std::memcpy(out, in, static_cast<size_t>(n) * sizeof(T));
    } else {
      for (int64_t i = 0; i < n; ++i) out[i] = in[i * stride];
    }
    out += n;
  });
}

// Writes x, viewed as [outer, part], into columns [column, column + part) of
// y viewed as [outer, row].
template <class T>
void concat_part(int64_t outer, int64_t part, int64_t row, int64_t column, const T* x, T* y) {
  for (int64_t o = 0; o < outer; ++o) {
    std::memcpy(y + o * row + column, x + o * part, static_cast<size_t>(part) * sizeof(T));
  }
}

}  // namespace i2x::kernels
