// The target's native float vector, through the GCC/Clang vector extension,
// so one kernel source compiles to AVX-512, AVX2, NEON or plain code. Every
// helper is elementwise IEEE arithmetic except where its comment says which
// lanes it sums and in what order: results do not depend on the ISA beyond
// FMA contraction (which -ffp-contract allows in the float path only).
#pragma once

#include <cstring>
#include <utility>

namespace i2x::kernels::simd {

#if defined(__AVX512F__)
inline constexpr int kF32Lanes = 16;
inline constexpr int kVectorRegisters = 32;
#elif defined(__AVX__)
inline constexpr int kF32Lanes = 8;
inline constexpr int kVectorRegisters = 16;
#elif defined(__aarch64__)
inline constexpr int kF32Lanes = 4;
inline constexpr int kVectorRegisters = 32;
#else
inline constexpr int kF32Lanes = 4;
inline constexpr int kVectorRegisters = 16;
#endif

using F32Vec = float __attribute__((vector_size(kF32Lanes * sizeof(float))));
using I32Vec = int __attribute__((vector_size(kF32Lanes * sizeof(int))));

// An unaligned load / store of kF32Lanes floats.
inline F32Vec load(const float* p) {
  F32Vec v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}
inline void store(float* p, F32Vec v) { std::memcpy(p, &v, sizeof(v)); }

// Every lane x (x - 0 is x for every float, -0 and NaN included).
inline F32Vec splat(float x) { return x - F32Vec{}; }

inline F32Vec max(F32Vec a, F32Vec b) { return a > b ? a : b; }
inline F32Vec min(F32Vec a, F32Vec b) { return a < b ? a : b; }

// Lanewise a >= 0 ? a : a * alpha, the LeakyReLU of the graph (exactly: a
// max(a, a * alpha) would give NaN for +inf when alpha is 0).
inline F32Vec leaky_relu(F32Vec a, float alpha) { return a >= 0.0f ? a : a * alpha; }

// The lanewise operations the reductions below fold with.
struct Add {
  F32Vec operator()(F32Vec a, F32Vec b) const { return a + b; }
};
struct Max {
  F32Vec operator()(F32Vec a, F32Vec b) const { return max(a, b); }
};

namespace detail {

// Lane i of fold_low (fold_high) for a vector of `width`-lane blocks: the low
// (high) half of block i / (width / 2) of the pair (a, b) laid side by side.
constexpr int fold_index(int lane, int width, bool high) {
  const int half = width / 2;
  const int block = lane / half;  // blocks of a come first, then b's
  return block * width + (high ? half : 0) + lane % half;
}

template <int Width, bool High, size_t... Lane>
inline F32Vec fold_pick(F32Vec a, F32Vec b, std::index_sequence<Lane...>) {
  // Indices at or past kF32Lanes select from b.
  return __builtin_shufflevector(a, b, fold_index(static_cast<int>(Lane), Width, High)...);
}

}  // namespace detail

// Pairwise reduction of blocks: a and b are read as blocks of `Width` lanes;
// the result holds, block by block, op(low half, high half) of every block of
// a and then of every block of b (blocks of Width / 2 lanes). Applied to H
// partial-sum vectors it leaves each one's partial sums in its own block.
template <int Width, class Op = Add>
inline F32Vec fold_pairs(F32Vec a, F32Vec b) {
  static_assert(Width >= 2 && Width <= kF32Lanes && kF32Lanes % Width == 0);
  using Lanes = std::make_index_sequence<kF32Lanes>;
  return Op{}(detail::fold_pick<Width, false>(a, b, Lanes{}),
              detail::fold_pick<Width, true>(a, b, Lanes{}));
}

namespace detail {

template <int Width, class Op>
inline F32Vec fold_to_lanes(F32Vec v) {
  if constexpr (Width == 1) {
    return v;
  } else {
    return fold_to_lanes<Width / 2, Op>(fold_pairs<Width, Op>(v, v));
  }
}

// N vectors, each holding blocks of Width lanes: fold them in pairs until
// one vector holds every source in its own block, then fold the blocks.
template <int N, int Width, class Op>
inline F32Vec reduce_blocks(const F32Vec (&v)[N]) {
  if constexpr (N == 1) {
    return fold_to_lanes<Width, Op>(v[0]);
  } else {
    F32Vec folded[N / 2];
    for (int i = 0; i < N / 2; ++i) folded[i] = fold_pairs<Width, Op>(v[2 * i], v[2 * i + 1]);
    return reduce_blocks<N / 2, Width / 2, Op>(folded);
  }
}

}  // namespace detail

// Lane i of the result is op over the lanes of v[i] (lanes from N on are
// unspecified), for N a power of two up to kF32Lanes: about N shuffles and
// ops for all N results, not N whole reductions. Each is taken by halving:
// for 16 lanes and Add ((l0 + l8) + (l4 + l12)) + ((l2 + l10) + (l6 + l14)) + ... .
template <int N, class Op = Add>
inline F32Vec reduce_each(const F32Vec (&v)[N]) {
  static_assert(N >= 1 && N <= kF32Lanes && (N & (N - 1)) == 0, "N is a power of two");
  return detail::reduce_blocks<N, kF32Lanes, Op>(v);
}

// The sum of the lanes of v, by halving as reduce_each.
inline float reduce_add(F32Vec v) { return detail::fold_to_lanes<kF32Lanes, Add>(v)[0]; }

inline float reduce_max(F32Vec v) { return detail::fold_to_lanes<kF32Lanes, Max>(v)[0]; }

}  // namespace i2x::kernels::simd
