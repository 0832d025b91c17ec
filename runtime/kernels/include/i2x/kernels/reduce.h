// Reductions over any set of axes, and ArgMax along one axis.
#pragma once

#include <cstdint>
#include <limits>
#include <type_traits>

#include "i2x/kernels/shape.h"
#include "i2x/kernels/simd.h"

namespace i2x::kernels {

enum class ReduceOp { kSum, kMean, kMax };

// `kept` walks the output (contiguous) with the input's strides in slot 0;
// `reduced` walks the reduced axes with the input's strides in slot 0.
struct ReduceShape {
  BroadcastShape kept;
  BroadcastShape reduced;
};

namespace detail {

// Float outputs whose inputs are neighbours, kChunks vectors of them at
// once: one lane per output, each summing its inputs in the order the
// one-output loop of reduce() does (a lanewise add or select is the scalar
// one), so the same bits on whole vectors.
template <int kChunks>
void reduce_block_f32(ReduceOp op, const BroadcastShape& reduced, const float* base, float* out,
                      int64_t count) {
  using simd::F32Vec;
  constexpr int kLanes = simd::kF32Lanes;
  const int64_t red_n = inner_dim(reduced);
  const int64_t red_stride = inner_stride(reduced, 0);
  const F32Vec init =
      simd::splat(op == ReduceOp::kMax ? std::numeric_limits<float>::lowest() : 0.0f);
  F32Vec acc[kChunks];
  for (int c = 0; c < kChunks; ++c) acc[c] = init;
  if (count > 0) {
    for_each_row<1>(reduced, [&](const int64_t* red_off) {
      const float* in = base + red_off[0];
      for (int64_t r = 0; r < red_n; ++r) {
        for (int c = 0; c < kChunks; ++c) {
          const F32Vec v = simd::load(in + r * red_stride + c * kLanes);
          acc[c] = op == ReduceOp::kMax ? (v > acc[c] ? v : acc[c]) : acc[c] + v;
        }
      }
    });
  }
  for (int c = 0; c < kChunks; ++c) {
    if (op == ReduceOp::kMean && count > 0) acc[c] = acc[c] / static_cast<float>(count);
    simd::store(out + c * kLanes, acc[c]);
  }
}

}  // namespace detail

template <class T>
void reduce(ReduceOp op, const ReduceShape& s, const T* x, T* y) {
  int64_t count = 1;
  for (int d = 0; d < s.reduced.rank; ++d) count *= s.reduced.dims[d];
  const int64_t kept_n = inner_dim(s.kept);
  const int64_t kept_stride = inner_stride(s.kept, 0);
  const int64_t red_n = inner_dim(s.reduced);
  const int64_t red_stride = inner_stride(s.reduced, 0);
  T* out = y;
  // Outputs whose inputs are neighbours (the reduced axes are not the last):
  // whole blocks of them at once.
  constexpr int kChunks = 2;
  constexpr int64_t kBlock = kChunks * simd::kF32Lanes;
  const bool neighbours = std::is_same_v<T, float> && kept_stride == 1 && red_stride != 1;
  const int64_t blocked = neighbours ? kept_n / kBlock * kBlock : 0;
  for_each_row<1>(s.kept, [&](const int64_t* kept_off) {
    if constexpr (std::is_same_v<T, float>) {
      for (int64_t k = 0; k < blocked; k += kBlock) {
        detail::reduce_block_f32<kChunks>(op, s.reduced, x + kept_off[0] + k, out + k, count);
      }
    }
    for (int64_t k = blocked; k < kept_n; ++k) {
      const T* base = x + kept_off[0] + k * kept_stride;
      T acc = op == ReduceOp::kMax ? std::numeric_limits<T>::lowest() : T{};
      if (count > 0) {
        for_each_row<1>(s.reduced, [&](const int64_t* red_off) {
          const T* in = base + red_off[0];
          for (int64_t r = 0; r < red_n; ++r) {
            const T v = in[r * red_stride];
            if (op == ReduceOp::kMax) {
              acc = v > acc ? v : acc;
            } else {
              acc += v;
            }
          }
        });
      }
      if (op == ReduceOp::kMean && count > 0) acc = acc / static_cast<T>(count);
      out[k] = acc;
    }
    out += kept_n;
  });
}

// Index of the largest value along the axis of x viewed as [outer, axis,
// inner]; ties go to the first (or, with select_last_index, the last) one.
template <class T>
void argmax(int64_t outer, int64_t axis, int64_t inner, bool select_last_index, const T* x,
            int64_t* y) {
  for (int64_t o = 0; o < outer; ++o) {
    for (int64_t i = 0; i < inner; ++i) {
      const T* in = x + o * axis * inner + i;
      int64_t best = 0;
      for (int64_t a = 1; a < axis; ++a) {
        const T v = in[a * inner];
        const T b = in[best * inner];
        if (v > b || (select_last_index && v == b)) best = a;
      }
      y[o * inner + i] = best;
    }
  }
}

}  // namespace i2x::kernels
