// The integer GEMM on AVX2: qs8_qc8w_gemm_2x16c4_avx2 (int8 activations) and
// qs16_qc8w_gemm_2x16c4_avx2 (int16), q_gemm's arguments with B packed
// (q_gemm_packed.h) and q_gemm's bits. Both sign-extend to int16 and multiply
// with VPMADDWD, which cannot saturate (|a * b| <= 2^15 * 2^7, a pair sum
// < 2^23), where VPMADDUBSW's int16 pair sum can; sums are exact in int32 up
// to kQGemmMaxK. Also the x86 epilogue (q_gemm_epilogue in 8 int32 lanes),
// which the AVX-512 variants share.
#pragma once

#if defined(__AVX2__)

#include <immintrin.h>

#include <cstdint>
#include <cstring>

#include "i2x/kernels/q_gemm_packed.h"

namespace i2x::kernels {
namespace x86 {

// saturate32(a + b) (VQADD): the wrapped sum, or INT32_MIN / MAX where the
// operands have one sign and the sum the other.
inline __m256i saturating_add(__m256i a, __m256i b) {
  const __m256i r = _mm256_add_epi32(a, b);
  const __m256i overflow = _mm256_and_si256(_mm256_xor_si256(a, r), _mm256_xor_si256(b, r));
  const __m256i sat = _mm256_xor_si256(_mm256_srai_epi32(a, 31), _mm256_set1_epi32(INT32_MAX));
  return _mm256_castps_si256(_mm256_blendv_ps(_mm256_castsi256_ps(r), _mm256_castsi256_ps(sat),
                                              _mm256_castsi256_ps(overflow)));
}

// saturating_left_shift(x, s), s in [0, 31] per lane (VQSHL): x << s, or
// INT32_MIN / MAX where shifting back does not give x.
inline __m256i saturating_left_shift(__m256i x, __m256i s) {
  const __m256i y = _mm256_sllv_epi32(x, s);
  const __m256i ok = _mm256_cmpeq_epi32(_mm256_srav_epi32(y, s), x);
  const __m256i sat = _mm256_xor_si256(_mm256_srai_epi32(x, 31), _mm256_set1_epi32(INT32_MAX));
  return _mm256_blendv_epi8(sat, y, ok);
}

// saturating_rounding_doubling_high_mul (VQRDMULH): bits 31..62 of the 64-bit
// a * b + 2^30 per lane; INT32_MIN * INT32_MIN gives INT32_MAX.
inline __m256i rounding_doubling_high_mul(__m256i a, __m256i b) {
  const __m256i round = _mm256_set1_epi64x(int64_t{1} << 30);
  const __m256i even = _mm256_add_epi64(_mm256_mul_epi32(a, b), round);
  const __m256i odd =
      _mm256_add_epi64(_mm256_mul_epi32(_mm256_srli_epi64(a, 32), _mm256_srli_epi64(b, 32)), round);
  const __m256i r =
      _mm256_blend_epi32(_mm256_srli_epi64(even, 31), _mm256_slli_epi64(odd, 1), 0xAA);
  const __m256i min = _mm256_set1_epi32(INT32_MIN);
  const __m256i both = _mm256_and_si256(_mm256_cmpeq_epi32(a, min), _mm256_cmpeq_epi32(b, min));
  return _mm256_xor_si256(r, both);  // 0x80000000 ^ ~0 = INT32_MAX
}

// The same where b is never INT32_MIN (so no product saturates).
inline __m256i rounding_doubling_high_mul_no_min(__m256i a, __m256i b) {
  const __m256i round = _mm256_set1_epi64x(int64_t{1} << 30);
  const __m256i even = _mm256_add_epi64(_mm256_mul_epi32(a, b), round);
  const __m256i odd =
      _mm256_add_epi64(_mm256_mul_epi32(_mm256_srli_epi64(a, 32), _mm256_srli_epi64(b, 32)), round);
  return _mm256_blend_epi32(_mm256_srli_epi64(even, 31), _mm256_slli_epi64(odd, 1), 0xAA);
}

// rounding_divide_by_pot(x, e), e in [0, 31] per lane (VRSHL by -e):
// (x >> e) + bit e - 1 of x (none for e = 0).
inline __m256i rounding_divide_by_pot(__m256i x, __m256i e) {
  const __m256i one = _mm256_set1_epi32(1);
  const __m256i e1 = _mm256_max_epi32(_mm256_sub_epi32(e, one), _mm256_setzero_si256());
  const __m256i bit =
      _mm256_and_si256(_mm256_srav_epi32(x, e1),
                       _mm256_and_si256(_mm256_cmpgt_epi32(e, _mm256_setzero_si256()), one));
  return _mm256_add_epi32(_mm256_srav_epi32(x, e), bit);
}

// multiply_by_quantized_multiplier with the shift split into left / right.
inline __m256i multiply_by_quantized_multiplier(__m256i x, __m256i multiplier, __m256i left,
                                                __m256i right) {
  return rounding_divide_by_pot(
      rounding_doubling_high_mul(saturating_left_shift(x, left), multiplier), right);
}

// q_gemm_epilogue of 8 sums (columns jj .. jj + 7 of the chunk), before the
// narrowing: the int32 results already in TC's symmetric range.
template <class TC>
inline __m256i epilogue8(__m256i acc, const int32_t* bias, int64_t jj, const QGemmColumns& p,
                         const QGemmEpilogue& e) {
  const auto at = [&](const int32_t* v) {
    return _mm256_load_si256(reinterpret_cast<const __m256i*>(v + jj));
  };
  if (p.bias_exact) {  // no overflow and no INT32_MIN possible: saturate32 is the identity
    if (p.has_bias)
      acc = _mm256_add_epi32(acc, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(bias + jj)));
  } else {
    if (p.has_bias)
      acc = saturating_add(acc, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(bias + jj)));
    acc = _mm256_max_epi32(acc, _mm256_set1_epi32(-INT32_MAX));
  }
  if (e.activation == Activation::kLeakyRelu) {
    const QuantizedMultiplier a = e.alpha;
    const __m256i neg = multiply_by_quantized_multiplier(acc, _mm256_set1_epi32(a.multiplier),
                                                         _mm256_set1_epi32(q_left_shift_of(a)),
                                                         _mm256_set1_epi32(q_right_shift_of(a)));
    acc = _mm256_blendv_epi8(acc, neg, _mm256_cmpgt_epi32(_mm256_setzero_si256(), acc));
  }
  __m256i y = p.any_left ? saturating_left_shift(acc, at(p.left)) : acc;
  y = p.any_min_multiplier ? rounding_doubling_high_mul(y, at(p.multiplier))
                           : rounding_doubling_high_mul_no_min(y, at(p.multiplier));
  // rounding_divide_by_pot(y, right) with its shift terms made per chunk.
  y = _mm256_add_epi32(_mm256_srav_epi32(y, at(p.right)),
                       _mm256_and_si256(_mm256_srav_epi32(y, at(p.right1)), at(p.round_bit)));
  if (e.activation == Activation::kRelu) y = _mm256_max_epi32(y, _mm256_setzero_si256());
  y = _mm256_min_epi32(y, _mm256_set1_epi32(kQMax<TC>));
  return _mm256_max_epi32(y, _mm256_set1_epi32(-kQMax<TC>));
}

// 8 results in range, narrowed to TC and stored (count <= 8 of them).
template <class TC>
inline void store8(__m256i y, TC* out, int64_t count) {
  const __m128i lo = _mm256_castsi256_si128(y);
  const __m128i hi = _mm256_extracti128_si256(y, 1);
  __m128i v = _mm_packs_epi32(lo, hi);  // exact: in range already
  if constexpr (sizeof(TC) == 1) v = _mm_packs_epi16(v, v);
  if (count >= 8) {
    std::memcpy(out, &v, 8 * sizeof(TC));
  } else {
    alignas(16) TC tmp[16];
    _mm_store_si128(reinterpret_cast<__m128i*>(tmp), v);
    std::memcpy(out, tmp, static_cast<size_t>(count) * sizeof(TC));
  }
}

// The epilogue of one row of a chunk, 8 columns at a time.
template <class TC>
inline void finish_row(const int32_t* sums, int64_t cols, int64_t i, int64_t j0,
                       const QGemmColumns& p, const QGemmEpilogue& e, TC* c_row) {
  alignas(32) int32_t row_bias[kQGemmChunk];
  const int32_t* bias = p.bias;
  if (p.bias_per_row) {
    q_gemm_row_bias(i, j0, cols, e, row_bias);
    bias = row_bias;
  }
  for (int64_t jj = 0; jj < cols; jj += 8) {
    const __m256i acc = _mm256_load_si256(reinterpret_cast<const __m256i*>(sums + jj));
    store8<TC>(epilogue8<TC>(acc, bias, jj, p, e), c_row + jj, cols - jj);
  }
}

// Four activations of a row sign-extended to int16 and broadcast: the
// (a0, a1), (a2, a3) pairs VPMADDWD multiplies with each column's 4 k.
template <class TA>
inline __m256i broadcast_group(const TA* row, int64_t p, int64_t k) {
  TA g[4];
  q_gemm_load_group(row, p, k, g);
  int16_t w[4];
  for (int q = 0; q < 4; ++q) w[q] = g[q];
  int64_t bits;
  std::memcpy(&bits, w, sizeof(bits));
  return _mm256_set1_epi64x(bits);
}

}  // namespace x86

// MR = 2 rows x 16 columns, 4 k per step: 8 accumulators of (column, k pair)
// lanes, 4 of B (16 columns x 4 k sign-extended), 1 of A, within 16 registers.
template <class TA>
inline void q_gemm_2x16c4_avx2_ukernel(int blocks, int64_t k, const TA* const* rows,
                                       const int8_t* packed, int32_t* sums) {
  const int64_t groups = q_gemm_packed_groups(k);
  for (int jb = 0; jb < blocks; ++jb) {
    const int8_t* b = packed + jb * groups * 64;
    __m256i acc[2][4];
    for (auto& r : acc)
      for (auto& v : r) v = _mm256_setzero_si256();
    for (int64_t g = 0; g < groups; ++g) {
      __m256i bv[4];
      for (int q = 0; q < 4; ++q) {
        bv[q] = _mm256_cvtepi8_epi16(
            _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + g * 64 + q * 16)));
      }
      for (int r = 0; r < 2; ++r) {
        const __m256i av = x86::broadcast_group(rows[r], g * 4, k);
        for (int q = 0; q < 4; ++q)
          acc[r][q] = _mm256_add_epi32(acc[r][q], _mm256_madd_epi16(av, bv[q]));
      }
    }
    // (c, k0 k1), (c, k2 k3) lane pairs -> one sum per column, in order.
    for (int r = 0; r < 2; ++r) {
      for (int h = 0; h < 2; ++h) {
        const __m256i s = _mm256_hadd_epi32(acc[r][2 * h], acc[r][2 * h + 1]);
        _mm256_store_si256(reinterpret_cast<__m256i*>(sums + r * kQGemmChunk + jb * 16 + h * 8),
                           _mm256_permute4x64_epi64(s, 0xD8));
      }
    }
  }
}

template <class TA, class TC>
void q_gemm_2x16c4_avx2(int64_t m, int64_t n, int64_t k, const TA* a, int64_t lda,
                        const int8_t* packed, TC* c, int64_t ldc, const QGemmEpilogue& e) {
  q_gemm_packed_walk<2, 4>(
      m, n, k, a, lda, packed, c, ldc, e, false,
      [](int blocks, int64_t kk, const TA* const* rows, const int8_t* block, int32_t* sums,
         const QGemmColumns&) { q_gemm_2x16c4_avx2_ukernel<TA>(blocks, kk, rows, block, sums); },
      [&](const int32_t* sums, int64_t cols, int64_t i, int64_t j0, const QGemmColumns& p,
          TC* c_row) { x86::finish_row<TC>(sums, cols, i, j0, p, e, c_row); });
}

// The named kernels: int8 and int16 activations, k <= kQGemmMaxK<TA>.
template <class TC>
void qs8_qc8w_gemm_2x16c4_avx2(int64_t m, int64_t n, int64_t k, const int8_t* a, int64_t lda,
                               const int8_t* packed, TC* c, int64_t ldc, const QGemmEpilogue& e) {
  q_gemm_2x16c4_avx2<int8_t, TC>(m, n, k, a, lda, packed, c, ldc, e);
}

template <class TC>
void qs16_qc8w_gemm_2x16c4_avx2(int64_t m, int64_t n, int64_t k, const int16_t* a, int64_t lda,
                                const int8_t* packed, TC* c, int64_t ldc, const QGemmEpilogue& e) {
  q_gemm_2x16c4_avx2<int16_t, TC>(m, n, k, a, lda, packed, c, ldc, e);
}

}  // namespace i2x::kernels

#endif  // __AVX2__
