#!/usr/bin/env bash
# Which generic kernels (runtime/kernels: unary, binary, Where, reduce,
# softmax, copy, cast) compile to vector code with the project's flags at a
# board's ISA. Compiles one small translation unit per kernel variant and
# reports "vector" when GCC says a loop vectorised (-fopt-info-vec) or the
# object holds packed float arithmetic (4 or more instructions: the explicit
# vectors of reduce()), else "scalar" (with the reason for
# the known ones in the kernels README).
#
#   scripts/check-vectorised.sh                       host: g++ -march=x86-64-v3
#   scripts/check-vectorised.sh aarch64-linux-gnu-g++ -mcpu=cortex-a76+dotprod
#   scripts/check-vectorised.sh arm-linux-gnueabihf-g++ -mcpu=cortex-a7 -mfpu=neon-vfpv4 -mfloat-abi=hard
set -euo pipefail
cd "$(dirname "$0")/.."
cxx="${1:-g++}"
shift || true
isa="${*:--march=x86-64-v3}"
flags="-std=c++20 -O3 -DNDEBUG $isa -fno-trapping-math -fno-math-errno -Iruntime/kernels/include"
case "$cxx" in
  *aarch64*) packed='\bf(add|mul|max|min|fmla|sqrt|div|neg|abs)\s+v[0-9]+\.4s|\b(bsl|bif|bit)\s+v[0-9]+\.16b|\bstr\s+q[0-9]+|\bstp\s+q' ;;
  *arm-*) packed='\bv(add|mul|max|min|fma|sqrt|neg|abs|bsl|bif|bit)\.f?(32)?\s+q[0-9]+|vst1\.32' ;;
  *) packed='\bv(add|sub|mul|div|max|min|sqrt|and|xor|blendv|fmadd[0-9]*)ps\s+.*[xy]mm|vmovups\s+%ymm' ;;
esac
objdump="${cxx%g++}objdump"  # the cross objdump beside a cross compiler
[ "$objdump" = objdump ] || command -v "$objdump" >/dev/null || objdump=objdump
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
header='#include "i2x/kernels/elementwise.h"
#include "i2x/kernels/binary.h"
#include "i2x/kernels/reduce.h"
#include "i2x/kernels/softmax.h"
#include "i2x/kernels/copy.h"
using namespace i2x::kernels;'
try() {  # name body
  printf '%s\n%s\n' "$header" "$2" >"$tmp/t.cc"
  loops=$("$cxx" $flags -c "$tmp/t.cc" -o "$tmp/t.o" -fopt-info-vec-optimized 2>&1 | grep -c "loop vectorized" || true)
  ops=$("$objdump" -d "$tmp/t.o" 2>/dev/null | grep -cE "$packed" || true)
  if [ "$loops" -gt 0 ] || [ "$ops" -ge 4 ]; then verdict=vector; else verdict=scalar; fi
  printf '%-18s %-7s (%s loops vectorised, %s packed instructions)\n' "$1" "$verdict" "$loops" "$ops"
}
for op in Identity Neg Abs Sqrt Exp Log Sin Cos Tanh Atan Sigmoid Relu LeakyRelu Clip; do
  try "unary $op" "void f(const float* x, float* y, int64_t n) { unary(UnaryOp::k$op, x, y, n, 0.2f, 1.0f); }"
done
for op in Add Sub Mul Div Pow Min Max; do
  try "binary $op" "void f(const BroadcastShape& s, const float* a, const float* b, float* y) { binary(BinaryOp::k$op, s, a, b, y); }"
done
for op in Equal Greater Less; do
  try "compare $op" "void f(const BroadcastShape& s, const float* a, const float* b, bool* y) { binary(BinaryOp::k$op, s, a, b, y); }"
done
try "where" "void f(const BroadcastShape& s, const bool* c, const float* a, const float* b, float* y) { where(s, c, a, b, y); }"
for op in Sum Mean Max; do
  try "reduce $op" "void f(const ReduceShape& s, const float* x, float* y) { reduce(ReduceOp::k$op, s, x, y); }"
done
try "softmax" "void f(int64_t o, int64_t a, int64_t i, const float* x, float* y) { softmax(o, a, i, x, y); }"
try "strided_copy" "void f(const BroadcastShape& s, int64_t off, const float* x, float* y) { strided_copy(s, off, x, y); }"
try "cast float>int64" "void f(const float* x, int64_t* y, int64_t n) { cast(x, y, n); }"
try "cast bool>float" "void f(const bool* x, float* y, int64_t n) { cast(x, y, n); }"
