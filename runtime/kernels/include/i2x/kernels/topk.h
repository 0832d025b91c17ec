// TopK along the axis of x viewed as [outer, axis, inner]: the k largest (or
// smallest) values in order, ties broken by the lower index as ONNX requires.
// An insertion into the outputs themselves, O(axis * k), needs no scratch.
#pragma once

#include <cstdint>

namespace i2x::kernels {

template <class T>
void topk(int64_t outer, int64_t axis, int64_t inner, int64_t k, bool largest, const T* x,
          T* values, int64_t* indices) {
  for (int64_t o = 0; o < outer; ++o) {
    for (int64_t i = 0; i < inner; ++i) {
      const T* in = x + o * axis * inner + i;
      T* v = values + o * k * inner + i;
      int64_t* idx = indices + o * k * inner + i;
      int64_t filled = 0;
      for (int64_t a = 0; a < axis; ++a) {
        const T candidate = in[a * inner];
        // Strictly better only: an equal value found later keeps its place behind.
        auto better = [&](T lhs, T rhs) { return largest ? lhs > rhs : lhs < rhs; };
        int64_t pos = filled;
        while (pos > 0 && better(candidate, v[(pos - 1) * inner])) --pos;
        if (pos >= k) continue;
        const int64_t last = filled < k ? filled : k - 1;
        for (int64_t j = last; j > pos; --j) {
          v[j * inner] = v[(j - 1) * inner];
          idx[j * inner] = idx[(j - 1) * inner];
        }
        v[pos * inner] = candidate;
        idx[pos * inner] = a;
        if (filled < k) ++filled;
      }
    }
  }
}

}  // namespace i2x::kernels
