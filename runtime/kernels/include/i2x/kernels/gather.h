// Gather and GatherElements. Indices come from model inputs, so they are
// untrusted: negative ones count from the end as ONNX says, and one still out
// of range yields zeros in its slot and is counted in the return value; no
// read ever leaves the data tensor.
#pragma once

#include <cstdint>
#include <cstring>

#include "i2x/kernels/shape.h"

namespace i2x::kernels {

template <class I>
bool normalize_index(I raw, int64_t extent, int64_t* index) {
  int64_t i = static_cast<int64_t>(raw);
  if (i < 0) i += extent;
  *index = i;
  return i >= 0 && i < extent;
}

// data viewed as [outer, axis, inner]; y is [outer, count, inner].
template <class T, class I>
int64_t gather(int64_t outer, int64_t axis, int64_t inner, const T* data, const I* indices,
               int64_t count, T* y) {
  int64_t bad = 0;
  if (inner == 1) {  // one element per slot: a strided copy per index, checked once
    for (int64_t c = 0; c < count; ++c) {
      int64_t index = 0;
      if (normalize_index(indices[c], axis, &index)) {
        const T* src = data + index;
        for (int64_t o = 0; o < outer; ++o) y[o * count + c] = src[o * axis];
      } else {
        bad += outer;
        for (int64_t o = 0; o < outer; ++o) y[o * count + c] = T{};
      }
    }
    return bad;
  }
  for (int64_t o = 0; o < outer; ++o) {
    for (int64_t c = 0; c < count; ++c) {
      T* out = y + (o * count + c) * inner;
      int64_t index = 0;
      if (normalize_index(indices[c], axis, &index)) {
        std::memcpy(out, data + (o * axis + index) * inner, static_cast<size_t>(inner) * sizeof(T));
      } else {
        ++bad;
        for (int64_t i = 0; i < inner; ++i) out[i] = T{};
      }
    }
  }
  return bad;
}

// y has the indices' shape, walked by `walk` with the data's strides in slot 0
// (the gathered axis's stride there is 0) and the indices' in slot 1; the
// index value, times `axis_stride`, selects along `axis_extent`.
template <class T, class I>
int64_t gather_elements(const BroadcastShape& walk, int64_t axis_extent, int64_t axis_stride,
                        const T* data, const I* indices, T* y) {
  int64_t bad = 0;
  const int64_t n = inner_dim(walk);
  const int64_t data_stride = inner_stride(walk, 0);
  const int64_t index_stride = inner_stride(walk, 1);
  T* out = y;
  for_each_row<2>(walk, [&](const int64_t* off) {
    for (int64_t i = 0; i < n; ++i) {
      int64_t index = 0;
      if (normalize_index(indices[off[1] + i * index_stride], axis_extent, &index)) {
        out[i] = data[off[0] + i * data_stride + index * axis_stride];
      } else {
        ++bad;
        out[i] = T{};
      }
    }
    out += n;
  });
  return bad;
}

}  // namespace i2x::kernels
