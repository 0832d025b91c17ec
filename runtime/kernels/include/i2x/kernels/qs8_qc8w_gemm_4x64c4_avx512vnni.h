// The integer GEMM on AVX-512 VNNI: qs8_qc8w_gemm_4x64c4_avx512vnni (int8
// activations, VPDPBUSD) and qs16_qc8w_gemm_4x32c4_avx512vnni (int16,
// VPDPWSSD on B sign-extended to int16), q_gemm's arguments with B packed
// (q_gemm_packed.h) and q_gemm's bits.
//
// VPDPBUSD multiplies unsigned by signed bytes, so A goes in as a + 128
// (a XOR 0x80: [-128, 127] -> [0, 255]) and 128 * sum_k B[k][j] is taken off
// afterwards (made once per chunk, q_gemm_prepare_columns). The intermediate
// sums may wrap in int32, but they are congruent to the true sum modulo 2^32
// and the true sum fits in int32 for k <= kQGemmMaxK: exact. VPDPWSSD's
// int16 x int16 pair sums cannot overflow either; neither uses a saturating
// form. The epilogue is the x86 one on 16 lanes with AVX-512 masks
// (x86::finish_row16: the same steps as x86::epilogue8).
#pragma once

#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512VNNI__)

#include <immintrin.h>

#include <cstdint>
#include <cstring>
#include <type_traits>

#include "i2x/kernels/q_gemm_packed.h"
#include "i2x/kernels/qs8_qc8w_gemm_2x16c4_avx2.h"

// GCC 12's AVX-512 intrinsics start from _mm512_undefined_epi32() (a
// self-initialised variable), which -Wuninitialized reports once they are
// inlined at -O3 (GCC PR 105593, fixed in GCC 13): not a bug of this code.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"

namespace i2x::kernels {
namespace x86 {

// saturate32(a + b) (VQADD) on 16 lanes.
inline __m512i saturating_add(__m512i a, __m512i b) {
  const __m512i r = _mm512_add_epi32(a, b);
  const __mmask16 overflow = _mm512_cmplt_epi32_mask(
      _mm512_and_si512(_mm512_xor_si512(a, r), _mm512_xor_si512(b, r)), _mm512_setzero_si512());
  const __m512i sat = _mm512_xor_si512(_mm512_srai_epi32(a, 31), _mm512_set1_epi32(INT32_MAX));
  return _mm512_mask_mov_epi32(r, overflow, sat);
}

// saturating_left_shift(x, s) (VQSHL) on 16 lanes, s in [0, 31].
inline __m512i saturating_left_shift(__m512i x, __m512i s) {
  const __m512i y = _mm512_sllv_epi32(x, s);
  const __mmask16 ok = _mm512_cmpeq_epi32_mask(_mm512_srav_epi32(y, s), x);
  const __m512i sat = _mm512_xor_si512(_mm512_srai_epi32(x, 31), _mm512_set1_epi32(INT32_MAX));
  return _mm512_mask_mov_epi32(sat, ok, y);
}

// saturating_rounding_doubling_high_mul (VQRDMULH) on 16 lanes; `check_min`:
// INT32_MIN * INT32_MIN may occur (gives INT32_MAX).
inline __m512i rounding_doubling_high_mul(__m512i a, __m512i b, bool check_min) {
  const __m512i round = _mm512_set1_epi64(int64_t{1} << 30);
  const __m512i even = _mm512_add_epi64(_mm512_mul_epi32(a, b), round);
  const __m512i odd =
      _mm512_add_epi64(_mm512_mul_epi32(_mm512_srli_epi64(a, 32), _mm512_srli_epi64(b, 32)), round);
  __m512i r =
      _mm512_mask_blend_epi32(0xAAAA, _mm512_srli_epi64(even, 31), _mm512_slli_epi64(odd, 1));
  if (check_min) {
    const __m512i min = _mm512_set1_epi32(INT32_MIN);
    const __mmask16 both = _mm512_cmpeq_epi32_mask(a, min) & _mm512_cmpeq_epi32_mask(b, min);
    r = _mm512_mask_mov_epi32(r, both, _mm512_set1_epi32(INT32_MAX));
  }
  return r;
}

// rounding_divide_by_pot(x, e) (VRSHL by -e) on 16 lanes, e in [0, 31].
inline __m512i rounding_divide_by_pot(__m512i x, __m512i e) {
  const __m512i one = _mm512_set1_epi32(1);
  const __mmask16 positive = _mm512_cmpgt_epi32_mask(e, _mm512_setzero_si512());
  const __m512i e1 = _mm512_max_epi32(_mm512_sub_epi32(e, one), _mm512_setzero_si512());
  const __m512i bit = _mm512_maskz_and_epi32(positive, _mm512_srav_epi32(x, e1), one);
  return _mm512_add_epi32(_mm512_srav_epi32(x, e), bit);
}

// q_gemm_epilogue of 16 sums (columns jj .. jj + 15 of the chunk), in TC's range.
template <class TC>
inline __m512i epilogue16(__m512i acc, const int32_t* bias, int64_t jj, const QGemmColumns& p,
                          const QGemmEpilogue& e) {
  const auto at = [&](const int32_t* v) { return _mm512_load_si512(v + jj); };
  if (p.bias_exact) {
    if (p.has_bias) acc = _mm512_add_epi32(acc, _mm512_loadu_si512(bias + jj));
  } else {
    if (p.has_bias) acc = saturating_add(acc, _mm512_loadu_si512(bias + jj));
    acc = _mm512_max_epi32(acc, _mm512_set1_epi32(-INT32_MAX));
  }
  if (e.activation == Activation::kLeakyRelu) {
    const QuantizedMultiplier a = e.alpha;
    const __mmask16 negative = _mm512_cmplt_epi32_mask(acc, _mm512_setzero_si512());
    __m512i t = saturating_left_shift(acc, _mm512_set1_epi32(q_left_shift_of(a)));
    t = rounding_doubling_high_mul(t, _mm512_set1_epi32(a.multiplier), true);
    t = rounding_divide_by_pot(t, _mm512_set1_epi32(q_right_shift_of(a)));
    acc = _mm512_mask_mov_epi32(acc, negative, t);
  }
  __m512i y = p.any_left ? saturating_left_shift(acc, at(p.left)) : acc;
  if (p.any_min_multiplier) {
    y = rounding_doubling_high_mul(y, at(p.multiplier), true);
    // rounding_divide_by_pot(y, right) with its shift terms made per chunk.
    y = _mm512_add_epi32(_mm512_srav_epi32(y, at(p.right)),
                         _mm512_and_si512(_mm512_srav_epi32(y, at(p.right1)), at(p.round_bit)));
  } else {  // both roundings in one 64-bit shift (QGemmColumns::fused_add)
    const __m512i m = at(p.multiplier);
    const __m512i even = _mm512_mul_epi32(y, m);
    const __m512i odd = _mm512_mul_epi32(_mm512_srli_epi64(y, 32), _mm512_srli_epi64(m, 32));
    const auto at64 = [&](const int64_t* v) { return _mm512_load_si512(v + jj / 2); };
    const __m512i re =
        _mm512_srav_epi64(_mm512_add_epi64(even, at64(p.fused_add[0])), at64(p.fused_shift[0]));
    const __m512i ro =
        _mm512_srav_epi64(_mm512_add_epi64(odd, at64(p.fused_add[1])), at64(p.fused_shift[1]));
    y = _mm512_mask_blend_epi32(0xAAAA, re, _mm512_slli_epi64(ro, 32));
  }
  if (e.activation == Activation::kRelu) y = _mm512_max_epi32(y, _mm512_setzero_si512());
  y = _mm512_min_epi32(y, _mm512_set1_epi32(kQMax<TC>));
  return _mm512_max_epi32(y, _mm512_set1_epi32(-kQMax<TC>));
}

inline __mmask16 block_mask(int64_t cols, int jb) {
  const int64_t left = cols - jb * 16;
  return left >= 16 ? __mmask16{0xFFFF} : static_cast<__mmask16>((1u << left) - 1);
}

// The store loop of both epilogues, over the blocks of one row of a chunk
// (cols columns): block(jb) gives columns 16 jb .. 16 jb + 15 requantized,
// activated and at least -kQMax<TC>; VPMOVSDB / VPMOVSDW narrow them into
// c_row, the tail masked, saturating at kQMax<TC> (the fast epilogue's upper
// clamp; exact after epilogue16's own). The fast path's blocks is a
// compile-time constant, so the loop unrolls there.
template <class TC, class Block>
inline void store_row16(int blocks, int64_t cols, TC* c_row, Block block) {
  for (int jb = 0; jb < blocks; ++jb) {
    const __m512i y = block(jb);
    if constexpr (sizeof(TC) == 1) {
      _mm512_mask_cvtsepi32_storeu_epi8(c_row + jb * 16, block_mask(cols, jb), y);
    } else {
      _mm512_mask_cvtsepi32_storeu_epi16(c_row + jb * 16, block_mask(cols, jb), y);
    }
  }
}

// The general epilogue of one row of a chunk (its sums, exact).
template <class TC>
inline void finish_row16(const int32_t* sums, int64_t cols, int64_t i, int64_t j0,
                         const QGemmColumns& p, const QGemmEpilogue& e, TC* c_row) {
  alignas(64) int32_t row_bias[kQGemmChunk];
  const int32_t* bias = p.bias;
  if (p.bias_per_row) {
    q_gemm_row_bias(i, j0, cols, e, row_bias);
    bias = row_bias;
  }
  store_row16(static_cast<int>((cols + 15) / 16), cols, c_row, [&](int jb) {
    return epilogue16<TC>(_mm512_load_si512(sums + jb * 16), bias, jb * 16, p, e);
  });
}

// The fast epilogue of one block of 16 columns, where the chunk allows it
// (fast_epilogue_ok): the bias with VPDPBUSD's correction folded in (bias -
// 128 colsum, wrapping: exact, since sum + bias cannot overflow), and both
// roundings of every column as one 64-bit product, addend and shift
// (QGemmColumns::fused_add); where every right shift e >= 1 (kHigh), the
// shift 31 + e is 32 + (e - 1): the high 32 bits of the sum, then a 32-bit
// arithmetic shift by e - 1 (nested floors compose; one instruction fewer
// than two 64-bit shifts). No saturating left shift, no INT32_MIN
// multiplier; the upper clamp is the narrowing store's own saturation
// (VPMOVSDB / VPMOVSDW saturate at kQMax<TC>), the lower one a VPMAXSD.
struct FastEpilogue16 {
  __m512i bias, multiplier_even, multiplier_odd, add_even, add_odd, shift_even, shift_odd;
  __m512i shift_high;  // e - 1 per column (kHigh)
};

// Every column's right shift is at least 1 (the kHigh form applies).
inline bool fast_epilogue_high(const QGemmColumns& p, int64_t cols) {
  for (int64_t jj = 0; jj < cols; ++jj) {
    if (p.right[jj] < 1) return false;
  }
  return true;
}

inline bool fast_epilogue_ok(const QGemmColumns& p, const QGemmEpilogue& e) {
  return p.bias_exact && !p.any_left && !p.any_min_multiplier &&
         (e.activation == Activation::kNone || e.activation == Activation::kRelu);
}

inline void make_fast_epilogue(const QGemmColumns& p, int blocks, bool correction,
                               FastEpilogue16* f) {
  for (int jb = 0; jb < blocks; ++jb) {
    const __m512i bias = _mm512_load_si512(p.bias + jb * 16);
    f[jb].bias =
        correction ? _mm512_sub_epi32(bias, _mm512_load_si512(p.correction + jb * 16)) : bias;
    f[jb].multiplier_even = _mm512_load_si512(p.multiplier + jb * 16);
    f[jb].multiplier_odd = _mm512_srli_epi64(f[jb].multiplier_even, 32);
    f[jb].add_even = _mm512_load_si512(p.fused_add[0] + jb * 8);
    f[jb].add_odd = _mm512_load_si512(p.fused_add[1] + jb * 8);
    f[jb].shift_even = _mm512_load_si512(p.fused_shift[0] + jb * 8);
    f[jb].shift_odd = _mm512_load_si512(p.fused_shift[1] + jb * 8);
    f[jb].shift_high = _mm512_max_epi32(
        _mm512_sub_epi32(_mm512_load_si512(p.right + jb * 16), _mm512_set1_epi32(1)),
        _mm512_setzero_si512());  // (columns past n: 0, never stored)
  }
}

// The fast epilogue of 16 sums (VPDPBUSD's offset not yet taken off), at
// least -kQMax<TC> (store_row16 saturates above). kBiasInSums: the tile
// started its sums at f.bias (the same int32 sums: additions mod 2^32
// commute, and bias_exact says the total does not overflow).
template <bool kHigh, bool kBiasInSums, class TC>
inline __m512i fast_epilogue16(__m512i acc, const FastEpilogue16& f, bool relu) {
  const __m512i y = kBiasInSums ? acc : _mm512_add_epi32(acc, f.bias);
  const __m512i even = _mm512_add_epi64(_mm512_mul_epi32(y, f.multiplier_even), f.add_even);
  const __m512i odd =
      _mm512_add_epi64(_mm512_mul_epi32(_mm512_srli_epi64(y, 32), f.multiplier_odd), f.add_odd);
  __m512i r;
  if constexpr (kHigh) {
    r = _mm512_srav_epi32(_mm512_mask_blend_epi32(0xAAAA, _mm512_srli_epi64(even, 32), odd),
                          f.shift_high);
  } else {
    r = _mm512_mask_blend_epi32(0xAAAA, _mm512_srav_epi64(even, f.shift_even),
                                _mm512_slli_epi64(_mm512_srav_epi64(odd, f.shift_odd), 32));
  }
  return _mm512_max_epi32(r, relu ? _mm512_setzero_si512() : _mm512_set1_epi32(-kQMax<TC>));
}

// The tiles of MR rows of one chunk through the fast epilogue: tile(i0,
// rows, acc) leaves each row's exact (or VPDPBUSD-offset) sums in acc.
template <int MR, int blocks, bool kHigh, bool kBiasInSums, class TA, class TC, class Tile>
inline void fast_chunk(int64_t m, const TA* a, int64_t lda, const FastEpilogue16* f, bool relu,
                       int64_t cols, TC* c, int64_t ldc, Tile tile) {
  for (int64_t i0 = 0; i0 < m; i0 += MR) {
    const TA* rows[MR];
    for (int r = 0; r < MR; ++r) rows[r] = a + (i0 + r < m ? i0 + r : m - 1) * lda;
    __m512i acc[MR][4];
    tile(rows, acc);
#pragma GCC unroll 4
    for (int r = 0; r < MR; ++r) {
      if (i0 + r >= m) break;
      store_row16(blocks, cols, c + (i0 + r) * ldc, [&](int jb) {
        return fast_epilogue16<kHigh, kBiasInSums, TC>(acc[r][jb], f[jb], relu);
      });
    }
  }
}

}  // namespace x86

// acc += VPDPBUSD(u, s) / VPDPWSSD(a, b) in place. Inline assembly: GCC 12's
// intrinsics for these (the accumulator is an input and the output) make it
// copy every accumulator twice per step and spill some (3x slower here).
inline void dpbusd(__m512i& acc, __m512i u, __m512i s) {
  asm("vpdpbusd %2, %1, %0" : "+v"(acc) : "v"(u), "v"(s));
}
inline void dpwssd(__m512i& acc, __m512i a, __m512i b) {
  asm("vpdpwssd %2, %1, %0" : "+v"(acc) : "v"(a), "v"(b));
}

// One group of 4 k: acc[r][jb] += (a_r + 128) . B (VPDPBUSD); a_r's 4 bytes
// are one 32-bit word, broadcast and flipped by one VPXORD {1to16}.
template <int blocks>
inline void qs8_vnni_group(__m512i (&acc)[4][4], const int32_t (&words)[4], const int8_t* b,
                           int64_t block_bytes) {
  const __m512i flip = _mm512_set1_epi32(static_cast<int32_t>(0x80808080u));
  __m512i bv[blocks];
#pragma GCC unroll 4
  for (int jb = 0; jb < blocks; ++jb) bv[jb] = _mm512_loadu_si512(b + jb * block_bytes);
#pragma GCC unroll 4
  for (int r = 0; r < 4; ++r) {
    const __m512i av = _mm512_xor_si512(_mm512_set1_epi32(words[r]), flip);
#pragma GCC unroll 4
    for (int jb = 0; jb < blocks; ++jb) dpbusd(acc[r][jb], av, bv[jb]);
  }
}

// 4 rows x NB (up to 4) blocks of 16 columns: 16 accumulators, 4 of B;
// the sums of (a + 128) . B, each started at start[jb] (or 0 without), left in acc.
template <int blocks>
__attribute__((noinline)) void qs8_qc8w_gemm_4x64c4_avx512vnni_tile(int64_t k,
                                                                    const int8_t* const* rows,
                                                                    const int8_t* packed,
                                                                    const __m512i* start,
                                                                    __m512i (&out)[4][4]) {
  constexpr int MR = 4;
  const int64_t block_bytes = q_gemm_packed_groups(k) * 64;
  __m512i acc[MR][4];  // local: registers (a caller's array could alias B's loads)
#pragma GCC unroll 4
  for (int r = 0; r < MR; ++r) {
#pragma GCC unroll 4
    for (int jb = 0; jb < 4; ++jb) {
      acc[r][jb] = start != nullptr && jb < blocks ? start[jb] : _mm512_setzero_si512();
    }
  }
  const int64_t full = k / 4;
  const int8_t* r0 = rows[0];
  const int8_t* r1 = rows[1];
  const int8_t* r2 = rows[2];
  const int8_t* r3 = rows[3];
  for (int64_t g = 0; g < full; ++g) {
    int32_t words[MR];
    std::memcpy(&words[0], r0 + g * 4, 4);
    std::memcpy(&words[1], r1 + g * 4, 4);
    std::memcpy(&words[2], r2 + g * 4, 4);
    std::memcpy(&words[3], r3 + g * 4, 4);
    qs8_vnni_group<blocks>(acc, words, packed + g * 64, block_bytes);
  }
  if (full * 4 < k) {  // the K tail: zeros past k (times B's zero rows), by masked loads
    const auto tail = static_cast<__mmask64>((uint64_t{1} << (k - full * 4)) - 1);
    int32_t words[MR];
    for (int r = 0; r < MR; ++r) {
      words[r] = _mm_cvtsi128_si32(
          _mm512_castsi512_si128(_mm512_maskz_loadu_epi8(tail, rows[r] + full * 4)));
    }
    qs8_vnni_group<blocks>(acc, words, packed + full * 64, block_bytes);
  }
#pragma GCC unroll 4
  for (int r = 0; r < MR; ++r) {
#pragma GCC unroll 4
    for (int jb = 0; jb < 4; ++jb) out[r][jb] = acc[r][jb];
  }
}

// The tile's sums, the correction taken off, into sums[r * kQGemmChunk + jj].
template <int blocks>
void qs8_qc8w_gemm_4x64c4_avx512vnni_ukernel(int64_t k, const int8_t* const* rows,
                                             const int8_t* packed, int32_t* sums,
                                             const int32_t* correction) {
  constexpr int MR = 4;
  __m512i acc[MR][4];
  qs8_qc8w_gemm_4x64c4_avx512vnni_tile<blocks>(k, rows, packed, nullptr, acc);
#pragma GCC unroll 4
  for (int jb = 0; jb < blocks; ++jb) {
    const __m512i corr = _mm512_load_si512(correction + jb * 16);
#pragma GCC unroll 4
    for (int r = 0; r < MR; ++r) {
      _mm512_store_si512(sums + r * kQGemmChunk + jb * 16, _mm512_sub_epi32(acc[r][jb], corr));
    }
  }
}

// The chunk of columns [j0, j0 + cols) through the fast epilogue, or false
// (nothing written) where the chunk does not allow it.
template <class TC>
bool qs8_qc8w_gemm_4x64c4_avx512vnni_fast(int64_t m, int64_t j0, int64_t cols, int64_t k,
                                          const int8_t* a, int64_t lda, const int8_t* packed, TC* c,
                                          int64_t ldc, const QGemmEpilogue& e,
                                          QGemmColumns* columns) {
  q_gemm_prepare_columns(j0, cols, k, packed, true, k * 128 * (int64_t{kQMax<int8_t>} + 1), e,
                         columns);
  if (!x86::fast_epilogue_ok(*columns, e)) return false;
  const int blocks = static_cast<int>((cols + 15) / 16);
  x86::FastEpilogue16 f[4];
  x86::make_fast_epilogue(*columns, blocks, true, f);
  const bool relu = e.activation == Activation::kRelu;
  const int8_t* block = packed + j0 / 16 * q_gemm_packed_groups(k) * 64;
  const bool high = x86::fast_epilogue_high(*columns, cols);
  __m512i start[4];  // the sums start at the bias less VPDPBUSD's offset
  for (int jb = 0; jb < blocks; ++jb) start[jb] = f[jb].bias;
  auto run = [&](auto nb) {
    constexpr int NB = decltype(nb)::value;
    auto tile = [&](const int8_t* const* rows, __m512i(&acc)[4][4]) {
      qs8_qc8w_gemm_4x64c4_avx512vnni_tile<NB>(k, rows, block, start, acc);
    };
    if (high) {
      x86::fast_chunk<4, NB, true, true>(m, a, lda, f, relu, cols, c + j0, ldc, tile);
    } else {
      x86::fast_chunk<4, NB, false, true>(m, a, lda, f, relu, cols, c + j0, ldc, tile);
    }
  };
  switch (blocks) {
    case 1:
      run(std::integral_constant<int, 1>{});
      break;
    case 2:
      run(std::integral_constant<int, 2>{});
      break;
    case 3:
      run(std::integral_constant<int, 3>{});
      break;
    default:
      run(std::integral_constant<int, 4>{});
      break;
  }
  return true;
}

template <class TC>
void qs8_qc8w_gemm_4x64c4_avx512vnni(int64_t m, int64_t n, int64_t k, const int8_t* a, int64_t lda,
                                     const int8_t* packed, TC* c, int64_t ldc,
                                     const QGemmEpilogue& e) {
  // Chunk by chunk the fast epilogue where it applies (every chunk of the
  // model's GEMMs), else the general walk for the whole call.
  QGemmColumns columns;
  int64_t j0 = 0;
  for (; j0 < n; j0 += 64) {
    const int64_t cols = n - j0 < 64 ? n - j0 : 64;
    if (!qs8_qc8w_gemm_4x64c4_avx512vnni_fast<TC>(m, j0, cols, k, a, lda, packed, c, ldc, e,
                                                  &columns))
      break;
  }
  if (j0 >= n) return;
  q_gemm_packed_walk<4, 4>(
      m, n, k, a, lda, packed, c, ldc, e, true,
      [](int blocks, int64_t kk, const int8_t* const* rows, const int8_t* block, int32_t* sums,
         const QGemmColumns& p) {
        switch (blocks) {
          case 1:
            return qs8_qc8w_gemm_4x64c4_avx512vnni_ukernel<1>(kk, rows, block, sums, p.correction);
          case 2:
            return qs8_qc8w_gemm_4x64c4_avx512vnni_ukernel<2>(kk, rows, block, sums, p.correction);
          case 3:
            return qs8_qc8w_gemm_4x64c4_avx512vnni_ukernel<3>(kk, rows, block, sums, p.correction);
          default:
            return qs8_qc8w_gemm_4x64c4_avx512vnni_ukernel<4>(kk, rows, block, sums, p.correction);
        }
      },
      [&](const int32_t* sums, int64_t cols, int64_t i, int64_t j0, const QGemmColumns& p,
          TC* c_row) { x86::finish_row16<TC>(sums, cols, i, j0, p, e, c_row); });
}

// One group of 4 k for int16 rows: B's 16 columns x 4 k widened to int16 (two
// registers per block), each row's 4 activations broadcast as one 64-bit word,
// VPDPWSSD into lanes (column, k pair).
template <int blocks>
inline void qs16_vnni_group(__m512i (&acc)[4][4], const int64_t (&words)[4], const int8_t* b,
                            int64_t block_bytes) {
  __m512i bv[2 * blocks];
#pragma GCC unroll 4
  for (int h = 0; h < 2 * blocks; ++h) {
    bv[h] = _mm512_cvtepi8_epi16(
        _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + h / 2 * block_bytes + h % 2 * 32)));
  }
#pragma GCC unroll 4
  for (int r = 0; r < 4; ++r) {
    const __m512i av = _mm512_set1_epi64(words[r]);
#pragma GCC unroll 4
    for (int h = 0; h < 2 * blocks; ++h) dpwssd(acc[r][h], av, bv[h]);
  }
}

// 4 rows x up to 2 blocks of 16 columns: 2 accumulators per block, lanes
// (column, k pair) as VPDPWSSD leaves them, 16 in all, each started at
// start[h] (or 0 without: qs16_bias_start lays a bias out for it).
// The column sums land in sums[r][jb] (jb < blocks).
template <int blocks>
__attribute__((noinline)) void qs16_qc8w_gemm_4x32c4_avx512vnni_tile(int64_t k,
                                                                     const int16_t* const* rows,
                                                                     const int8_t* packed,
                                                                     const __m512i* start,
                                                                     __m512i (&sums)[4][4]) {
  constexpr int MR = 4;
  const int64_t block_bytes = q_gemm_packed_groups(k) * 64;
  __m512i acc[MR][4];
#pragma GCC unroll 4
  for (int r = 0; r < MR; ++r) {
#pragma GCC unroll 4
    for (int h = 0; h < 4; ++h) {
      acc[r][h] = start != nullptr && h < 2 * blocks ? start[h] : _mm512_setzero_si512();
    }
  }
  const int64_t full = k / 4;
  const int16_t* r0 = rows[0];
  const int16_t* r1 = rows[1];
  const int16_t* r2 = rows[2];
  const int16_t* r3 = rows[3];
  for (int64_t g = 0; g < full; ++g) {
    int64_t words[MR];
    std::memcpy(&words[0], r0 + g * 4, 8);
    std::memcpy(&words[1], r1 + g * 4, 8);
    std::memcpy(&words[2], r2 + g * 4, 8);
    std::memcpy(&words[3], r3 + g * 4, 8);
    qs16_vnni_group<blocks>(acc, words, packed + g * 64, block_bytes);
  }
  if (full * 4 < k) {  // the K tail: zeros past k, by masked loads
    const auto tail = static_cast<__mmask32>((1u << (k - full * 4)) - 1);
    int64_t words[MR];
    for (int r = 0; r < MR; ++r) {
      words[r] = _mm_cvtsi128_si64(
          _mm512_castsi512_si128(_mm512_maskz_loadu_epi16(tail, rows[r] + full * 4)));
    }
    qs16_vnni_group<blocks>(acc, words, packed + full * 64, block_bytes);
  }
  // Lanes (c, k0 k1), (c, k2 k3) of columns 0-7 and 8-15 -> 16 column sums.
  const __m512i even = _mm512_set_epi32(30, 28, 26, 24, 22, 20, 18, 16, 14, 12, 10, 8, 6, 4, 2, 0);
  const __m512i odd = _mm512_set_epi32(31, 29, 27, 25, 23, 21, 19, 17, 15, 13, 11, 9, 7, 5, 3, 1);
#pragma GCC unroll 2
  for (int jb = 0; jb < blocks; ++jb) {
#pragma GCC unroll 4
    for (int r = 0; r < MR; ++r) {
      const __m512i lo = acc[r][2 * jb];
      const __m512i hi = acc[r][2 * jb + 1];
      sums[r][jb] = _mm512_add_epi32(_mm512_permutex2var_epi32(lo, even, hi),
                                     _mm512_permutex2var_epi32(lo, odd, hi));
    }
  }
}

template <int blocks>
void qs16_qc8w_gemm_4x32c4_avx512vnni_ukernel(int64_t k, const int16_t* const* rows,
                                              const int8_t* packed, int32_t* sums) {
  __m512i v[4][4];
  qs16_qc8w_gemm_4x32c4_avx512vnni_tile<blocks>(k, rows, packed, nullptr, v);
  for (int jb = 0; jb < blocks; ++jb) {
    for (int r = 0; r < 4; ++r) _mm512_store_si512(sums + r * kQGemmChunk + jb * 16, v[r][jb]);
  }
}

// The two accumulator starts of a block whose column sums (the tile's final
// even + odd lane fold) are then bias[0, 16): columns 0-7 on the even lanes
// of the first, 8-15 on the even lanes of the second, odd lanes 0.
inline void qs16_bias_start(__m512i bias, __m512i* start) {
  const __m512i low = _mm512_set_epi32(0, 7, 0, 6, 0, 5, 0, 4, 0, 3, 0, 2, 0, 1, 0, 0);
  const __m512i high = _mm512_add_epi32(low, _mm512_set1_epi32(8));
  start[0] = _mm512_maskz_permutexvar_epi32(0x5555, low, bias);
  start[1] = _mm512_maskz_permutexvar_epi32(0x5555, high, bias);
}

// As qs8_qc8w_gemm_4x64c4_avx512vnni_fast, 32 columns to a chunk.
template <class TC>
bool qs16_qc8w_gemm_4x32c4_avx512vnni_fast(int64_t m, int64_t j0, int64_t cols, int64_t k,
                                           const int16_t* a, int64_t lda, const int8_t* packed,
                                           TC* c, int64_t ldc, const QGemmEpilogue& e,
                                           QGemmColumns* columns) {
  q_gemm_prepare_columns(j0, cols, k, packed, false, k * 128 * (int64_t{kQMax<int16_t>} + 1), e,
                         columns);
  if (!x86::fast_epilogue_ok(*columns, e)) return false;
  const int blocks = static_cast<int>((cols + 15) / 16);
  x86::FastEpilogue16 f[2];
  x86::make_fast_epilogue(*columns, blocks, false, f);
  const bool relu = e.activation == Activation::kRelu;
  const int8_t* block = packed + j0 / 16 * q_gemm_packed_groups(k) * 64;
  const bool high = x86::fast_epilogue_high(*columns, cols);
  __m512i start[4];  // the sums start at the bias
  for (int jb = 0; jb < blocks; ++jb) qs16_bias_start(f[jb].bias, start + 2 * jb);
  auto run = [&](auto nb) {
    constexpr int NB = decltype(nb)::value;
    auto tile = [&](const int16_t* const* rows, __m512i(&acc)[4][4]) {
      qs16_qc8w_gemm_4x32c4_avx512vnni_tile<NB>(k, rows, block, start, acc);
    };
    if (high) {
      x86::fast_chunk<4, NB, true, true>(m, a, lda, f, relu, cols, c + j0, ldc, tile);
    } else {
      x86::fast_chunk<4, NB, false, true>(m, a, lda, f, relu, cols, c + j0, ldc, tile);
    }
  };
  if (blocks == 1) {
    run(std::integral_constant<int, 1>{});
  } else {
    run(std::integral_constant<int, 2>{});
  }
  return true;
}

template <class TC>
void qs16_qc8w_gemm_4x32c4_avx512vnni(int64_t m, int64_t n, int64_t k, const int16_t* a,
                                      int64_t lda, const int8_t* packed, TC* c, int64_t ldc,
                                      const QGemmEpilogue& e) {
  QGemmColumns columns;
  int64_t j0 = 0;
  for (; j0 < n; j0 += 32) {
    const int64_t cols = n - j0 < 32 ? n - j0 : 32;
    if (!qs16_qc8w_gemm_4x32c4_avx512vnni_fast<TC>(m, j0, cols, k, a, lda, packed, c, ldc, e,
                                                   &columns))
      break;
  }
  if (j0 >= n) return;
  q_gemm_packed_walk<4, 2>(
      m, n, k, a, lda, packed, c, ldc, e, false,
      [](int blocks, int64_t kk, const int16_t* const* rows, const int8_t* block, int32_t* sums,
         const QGemmColumns&) {
        if (blocks == 1) return qs16_qc8w_gemm_4x32c4_avx512vnni_ukernel<1>(kk, rows, block, sums);
        qs16_qc8w_gemm_4x32c4_avx512vnni_ukernel<2>(kk, rows, block, sums);
      },
      [&](const int32_t* sums, int64_t cols, int64_t i, int64_t j0, const QGemmColumns& p,
          TC* c_row) { x86::finish_row16<TC>(sums, cols, i, j0, p, e, c_row); });
}

}  // namespace i2x::kernels

#pragma GCC diagnostic pop

#endif  // AVX-512 VNNI
