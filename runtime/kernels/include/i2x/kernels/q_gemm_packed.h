// The packed weight layout every SIMD integer GEMM reads (qs8_qc8w_gemm_* /
// qs16_qc8w_gemm_*), the generation-time packer, the scalar GEMM on that
// layout (the fallback where no SIMD variant is compiled) and the driver the
// SIMD variants share. All of them give q_gemm's bits (q_gemm.h defines them).
//
// Layout ("16c4", one for every ISA): B [K, N] in blocks of 16 columns (the
// last padded with zero columns) and groups of 4 k (the last padded with zero
// rows); byte (block jb, group g, column c, q) at ((jb * G + g) * 16 + c) * 4
// + q holds B[4g + q][16 jb + c], G = ceil(K / 4). A 16-column block of one
// group is 64 bytes: one AVX-512 register for VPDPBUSD / VPDPWSSD (16 int32
// lanes of 4 k), four NEON registers for SDOT (4 columns x 4 k each), or,
// sign-extended to int16, the pairs VPMADDWD / SMLAL multiply. The zero
// padding adds nothing to a sum, so no variant needs a K or N tail in B.
#pragma once

#include <cstdint>
#include <cstring>

#include "i2x/kernels/q_gemm.h"

namespace i2x::kernels {

inline constexpr int64_t kQGemmPackedColumns = 16;  // columns per block
inline constexpr int64_t kQGemmPackedDepth = 4;     // k per group

// Groups of 4 k, blocks of 16 columns, and the packed size in bytes.
inline constexpr int64_t q_gemm_packed_groups(int64_t k) { return (k + 3) / 4; }
inline constexpr int64_t q_gemm_packed_blocks(int64_t n) { return (n + 15) / 16; }
inline constexpr int64_t q_gemm_packed_size(int64_t k, int64_t n) {
  return q_gemm_packed_blocks(n) * q_gemm_packed_groups(k) * 64;
}

// GENERATION TIME (and tests): B [K, N] (rows ldb apart) into `out`
// (q_gemm_packed_size(k, n) bytes) in the layout above.
inline void q_gemm_pack_b(int64_t k, int64_t n, const int8_t* b, int64_t ldb, int8_t* out) {
  const int64_t groups = q_gemm_packed_groups(k);
  std::memset(out, 0, static_cast<size_t>(q_gemm_packed_size(k, n)));
  for (int64_t p = 0; p < k; ++p) {
    for (int64_t j = 0; j < n; ++j) {
      out[((j / 16 * groups + p / 4) * 16 + j % 16) * 4 + p % 4] = b[p * ldb + j];
    }
  }
}

// The element B[p][j] of a packed B.
inline int8_t q_gemm_packed_at(const int8_t* packed, int64_t k, int64_t p, int64_t j) {
  return packed[((j / 16 * q_gemm_packed_groups(k) + p / 4) * 16 + j % 16) * 4 + p % 4];
}

// q_gemm on a packed B, scalar: the same sums (exact, int32 up to
// kQGemmMaxK<TA>, int64 beyond) and q_gemm_epilogue, so the same bits. What
// q_gemm_simd calls where the build has no SIMD variant (armv7, generic
// x86-64). Up to kQGemmPackedTileK, each 16-column block is unpacked into a
// [K, 16] tile on the stack once per call, and every row then sums along it
// as q_gemm_row_block does (contiguous columns: the compiler vectorises it).
inline constexpr int64_t kQGemmPackedTileK = 512;

template <class TA, class TC>
void q_gemm_packed(int64_t m, int64_t n, int64_t k, const TA* a, int64_t lda, const int8_t* packed,
                   TC* c, int64_t ldc, const QGemmEpilogue& e) {
  const int64_t groups = q_gemm_packed_groups(k);
  if (k > kQGemmPackedTileK || k > kQGemmMaxK<TA>) {
    for (int64_t i = 0; i < m; ++i) {
      for (int64_t j = 0; j < n; ++j) {
        const int8_t* col = packed + (j / 16 * groups * 16 + j % 16) * 4;
        int64_t sum = 0;
        for (int64_t p = 0; p < k; ++p) sum += int64_t{a[i * lda + p]} * col[p / 4 * 64 + p % 4];
        c[i * ldc + j] = q_gemm_epilogue<TC>(sum, i, j, e);
      }
    }
    return;
  }
  int8_t tile[kQGemmPackedTileK * 16];
  for (int64_t j0 = 0; j0 < n; j0 += 16) {
    const int8_t* block = packed + j0 / 16 * groups * 64;
    for (int64_t p = 0; p < k; ++p) {
      for (int64_t jj = 0; jj < 16; ++jj) tile[p * 16 + jj] = block[(p / 4 * 16 + jj) * 4 + p % 4];
    }
    const int64_t nb = n - j0 < 16 ? n - j0 : 16;
    for (int64_t i = 0; i < m; ++i) {
      int32_t acc[16] = {};
      const TA* row = a + i * lda;
      for (int64_t p = 0; p < k; ++p) {
        const int32_t av = row[p];
        for (int64_t jj = 0; jj < 16; ++jj) acc[jj] += av * int32_t{tile[p * 16 + jj]};
      }
      for (int64_t jj = 0; jj < nb; ++jj) {
        c[i * ldc + j0 + jj] = q_gemm_epilogue<TC>(int64_t{acc[jj]}, i, j0 + jj, e);
      }
    }
  }
}

// The per-column epilogue terms of one chunk of up to kQGemmChunk columns,
// made once per chunk and shared by all its rows: the bias (when it has no
// row stride), the multiplier split into its VQSHL and VRSHL shifts, and
// (VPDPBUSD only) 128 * the column sum of B. Columns past n are zero.
inline constexpr int64_t kQGemmChunk = 64;

struct QGemmColumns {
  alignas(64) int32_t bias[kQGemmChunk];
  alignas(64) int32_t multiplier[kQGemmChunk];
  alignas(64) int32_t left[kQGemmChunk];   // max(shift, 0)
  alignas(64) int32_t right[kQGemmChunk];  // max(-shift, 0)
  // For x86's rounding shift (x >> right) + (x >> right1 & round_bit): right1 =
  // max(right - 1, 0), round_bit = right > 0 ? 1 : 0.
  alignas(64) int32_t right1[kQGemmChunk];
  alignas(64) int32_t round_bit[kQGemmChunk];
  // SRDHM and the rounding shift fused (AVX-512, no INT32_MIN multiplier):
  // floor((floor((p + 2^30) / 2^31) + 2^(e-1)) / 2^e) = (p + 2^30 + [e > 0]
  // 2^(30+e)) >> (31 + e) for the 64-bit product p (nested floor divisions
  // by powers of 2 compose; |p| < 2^62, so the sum cannot overflow). Per
  // column, even and odd columns apart, as 64-bit lanes: the addend, the shift.
  alignas(64) int64_t fused_add[2][kQGemmChunk / 2];
  alignas(64) int64_t fused_shift[2][kQGemmChunk / 2];
  alignas(64) int32_t correction[kQGemmChunk];
  bool has_bias = false;
  bool bias_per_row = false;  // bias_row_stride != 0: the rows fill their own
  // Steps a chunk may skip because they cannot change a value there (x86,
  // where each is several instructions): the saturation of sum + bias when
  // |sum| <= sum_bound and |bias| leave int32 no way to overflow (nor reach
  // INT32_MIN); the saturating left shift when every shift is <= 0; the
  // INT32_MIN * INT32_MIN case of SRDHM when no multiplier is INT32_MIN.
  bool bias_exact = false;
  bool any_left = false;
  bool any_min_multiplier = false;
};

// The two shifts of multiply_by_quantized_multiplier for m, each clamped to
// [0, 31] as saturating_left_shift and rounding_divide_by_pot clamp theirs
// (a vector shift by more than 31 gives other bits on every ISA).
inline int32_t q_left_shift_of(QuantizedMultiplier m) {
  return m.shift <= 0 ? 0 : (m.shift > 31 ? 31 : m.shift);
}
inline int32_t q_right_shift_of(QuantizedMultiplier m) {
  return m.shift >= 0 ? 0 : (m.shift < -31 ? 31 : -m.shift);
}

// sum_bound: the largest |sum| of k products (k * 128 * (kQMax<TA> + 1)).
inline void q_gemm_prepare_columns(int64_t j0, int64_t cols, int64_t k, const int8_t* packed,
                                   bool correction, int64_t sum_bound, const QGemmEpilogue& e,
                                   QGemmColumns* p) {
  std::memset(static_cast<void*>(p), 0, sizeof(QGemmColumns));
  p->has_bias = e.bias != nullptr;
  p->bias_per_row = p->has_bias && e.bias_row_stride != 0;
  int64_t max_bias = 0;
  for (int64_t jj = 0; jj < cols; ++jj) {
    const int64_t j = j0 + jj;
    const QuantizedMultiplier m = e.requant[j * e.requant_stride];
    p->multiplier[jj] = m.multiplier;
    p->left[jj] = q_left_shift_of(m);
    p->right[jj] = q_right_shift_of(m);
    const int32_t right = p->right[jj];
    p->fused_add[jj % 2][jj / 2] =
        (int64_t{1} << 30) + (right > 0 ? int64_t{1} << (30 + right) : 0);
    p->fused_shift[jj % 2][jj / 2] = 31 + right;
    p->right1[jj] = p->right[jj] > 0 ? p->right[jj] - 1 : 0;
    p->round_bit[jj] = p->right[jj] > 0 ? 1 : 0;
    p->any_left = p->any_left || p->left[jj] > 0;
    p->any_min_multiplier = p->any_min_multiplier || m.multiplier == INT32_MIN;
    if (p->has_bias && !p->bias_per_row) {
      p->bias[jj] = e.bias[j * e.bias_column_stride];
      const int64_t b = p->bias[jj] < 0 ? -int64_t{p->bias[jj]} : p->bias[jj];
      max_bias = b > max_bias ? b : max_bias;
    }
  }
  if (correction) {  // 128 * the column sums, mod 2^32 as the kernel's sums wrap
    // B's bytes in their packed order (the zero padding adds nothing): one
    // pass over the chunk's blocks, 4 k of 16 columns at a time.
    const int64_t groups = q_gemm_packed_groups(k);
    for (int64_t jb = 0; jb * 16 < cols; ++jb) {
      const int8_t* block = packed + ((j0 / 16) + jb) * groups * 64;
      uint32_t s[16] = {};
      for (int64_t g = 0; g < groups; ++g) {
        for (int64_t c = 0; c < 16; ++c) {
          const int8_t* q = block + g * 64 + c * 4;
          s[c] += static_cast<uint32_t>(int32_t{q[0]} + q[1] + q[2] + q[3]);
        }
      }
      for (int64_t c = 0; c < 16 && jb * 16 + c < cols; ++c) {
        p->correction[jb * 16 + c] = static_cast<int32_t>(s[c] * 128u);
      }
    }
  }
  p->bias_exact = !p->bias_per_row && sum_bound + max_bias < INT32_MAX;
}

// The bias of row i over the chunk's columns where it has a row stride.
inline void q_gemm_row_bias(int64_t i, int64_t j0, int64_t cols, const QGemmEpilogue& e,
                            int32_t* out) {
  for (int64_t jj = 0; jj < kQGemmChunk; ++jj) {
    out[jj] = jj < cols ? e.bias[i * e.bias_row_stride + (j0 + jj) * e.bias_column_stride] : 0;
  }
}

// The walk every SIMD variant shares: C in chunks of up to NB * 16 columns
// (the epilogue terms made once per chunk), each chunk in tiles of MR rows
// (the last tile repeats its last row, and stores only the real ones).
// ukernel(blocks, k, a_rows, packed_block, sums, columns) leaves the exact int32 sums of
// MR rows x blocks * 16 columns in sums[r * kQGemmChunk + jj]; finish(sums_row,
// cols, i, j0, columns, c_row) applies the epilogue to one row.
template <int MR, int NB, class TA, class TC, class Ukernel, class Finish>
void q_gemm_packed_walk(int64_t m, int64_t n, int64_t k, const TA* a, int64_t lda,
                        const int8_t* packed, TC* c, int64_t ldc, const QGemmEpilogue& e,
                        bool correction, Ukernel ukernel, Finish finish) {
  static_assert(NB * 16 <= kQGemmChunk);
  const int64_t groups = q_gemm_packed_groups(k);
  QGemmColumns columns;
  alignas(64) int32_t sums[MR * kQGemmChunk];
  for (int64_t j0 = 0; j0 < n; j0 += NB * 16) {
    const int64_t cols = n - j0 < NB * 16 ? n - j0 : NB * 16;
    const int blocks = static_cast<int>((cols + 15) / 16);
    const int8_t* block = packed + j0 / 16 * groups * 64;
    q_gemm_prepare_columns(j0, cols, k, packed, correction, k * 128 * (int64_t{kQMax<TA>} + 1), e,
                           &columns);
    for (int64_t i0 = 0; i0 < m; i0 += MR) {
      const TA* rows[MR];
      for (int r = 0; r < MR; ++r) rows[r] = a + (i0 + r < m ? i0 + r : m - 1) * lda;
      ukernel(blocks, k, rows, block, sums, columns);
      for (int r = 0; r < MR && i0 + r < m; ++r) {
        finish(sums + r * kQGemmChunk, cols, i0 + r, j0, columns, c + (i0 + r) * ldc + j0);
      }
    }
  }
}

// The 4 activations A[p .. p + 3] of a row as one 32-bit word (int8) or two
// (int16), zero past k: the K tail of a row is never read past its end.
template <class TA>
inline void q_gemm_load_group(const TA* row, int64_t p, int64_t k, TA out[4]) {
  if (p + 4 <= k) {
    std::memcpy(out, row + p, 4 * sizeof(TA));
    return;
  }
  for (int64_t q = 0; q < 4; ++q) out[q] = p + q < k ? row[p + q] : TA{0};
}

}  // namespace i2x::kernels
