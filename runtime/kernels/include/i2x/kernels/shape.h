// Shapes the code generator hands to kernels: constant, rank-bounded and
// already simplified (adjacent dimensions merged), so kernels never allocate.
#pragma once

#include <cstdint>

namespace i2x::kernels {

inline constexpr int kMaxRank = 8;

// An N-d walk over `dims` reading up to three operands, each with its own
// element strides (0 where the operand is broadcast along that dimension).
struct BroadcastShape {
  int rank = 0;
  int64_t dims[kMaxRank] = {};
  int64_t strides[3][kMaxRank] = {};
};

// Visits every index of dims[0..rank-1) but the last, passing the element
// offset of each operand; the caller loops over the last dimension itself.
// Rank 0 (a scalar) is one call with all offsets zero.
template <int kOperands, class RowFn>
void for_each_row(const BroadcastShape& s, RowFn&& row) {
  int64_t offset[kOperands] = {};
  for (int d = 0; d < s.rank; ++d) {
    if (s.dims[d] == 0) return;
  }
  if (s.rank <= 1) {
    row(offset);
    return;
  }
  int64_t index[kMaxRank] = {};
  const int outer = s.rank - 1;
  while (true) {
    row(offset);
    int d = outer - 1;
    for (; d >= 0; --d) {
      ++index[d];
      for (int o = 0; o < kOperands; ++o) offset[o] += s.strides[o][d];
      if (index[d] < s.dims[d]) break;
      for (int o = 0; o < kOperands; ++o) offset[o] -= s.strides[o][d] * s.dims[d];
      index[d] = 0;
    }
    if (d < 0) return;
  }
}

inline int64_t inner_dim(const BroadcastShape& s) { return s.rank == 0 ? 1 : s.dims[s.rank - 1]; }

inline int64_t inner_stride(const BroadcastShape& s, int operand) {
  return s.rank == 0 ? 0 : s.strides[operand][s.rank - 1];
}

}  // namespace i2x::kernels
