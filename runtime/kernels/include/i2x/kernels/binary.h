// Broadcasting binary elementwise kernels and Where. The output is contiguous
// over the walk's dims; it may alias an input of the same shape.
#pragma once

#include <cmath>
#include <cstdint>
#include <type_traits>

#include "i2x/kernels/shape.h"

namespace i2x::kernels {

enum class BinaryOp { kAdd, kSub, kMul, kDiv, kPow, kMin, kMax, kEqual, kGreater, kLess, kAnd };

template <class A, class B, class R, class Fn>
void broadcast2(const BroadcastShape& s, const A* a, const B* b, R* y, Fn fn) {
  const int64_t n = inner_dim(s);
  const int64_t sa = inner_stride(s, 0);
  const int64_t sb = inner_stride(s, 1);
  R* out = y;
  for_each_row<2>(s, [&](const int64_t* off) {
    const A* pa = a + off[0];
    const B* pb = b + off[1];
    if (sa == 1 && sb == 1) {
      for (int64_t i = 0; i < n; ++i) out[i] = fn(pa[i], pb[i]);
    } else if (sa == 1 && sb == 0) {
      const B vb = *pb;
      for (int64_t i = 0; i < n; ++i) out[i] = fn(pa[i], vb);
    } else if (sa == 0 && sb == 1) {
      const A va = *pa;
      for (int64_t i = 0; i < n; ++i) out[i] = fn(va, pb[i]);
    } else {
      for (int64_t i = 0; i < n; ++i) out[i] = fn(pa[i * sa], pb[i * sb]);
    }
    out += n;
  });
}

// Integer division by zero yields 0 instead of trapping: the inputs of a
// generated model are untrusted.
template <class A, class B, class R>
void binary(BinaryOp op, const BroadcastShape& s, const A* a, const B* b, R* y) {
  switch (op) {
    case BinaryOp::kAdd:
      return broadcast2(s, a, b, y, [](A u, B v) { return static_cast<R>(u + v); });
    case BinaryOp::kSub:
      return broadcast2(s, a, b, y, [](A u, B v) { return static_cast<R>(u - v); });
    case BinaryOp::kMul:
      return broadcast2(s, a, b, y, [](A u, B v) { return static_cast<R>(u * v); });
    case BinaryOp::kDiv:
      return broadcast2(s, a, b, y, [](A u, B v) {
        if constexpr (std::is_integral_v<A> && std::is_integral_v<B>) {
          if (v == B{}) return R{};
        }
        return static_cast<R>(u / v);
      });
    case BinaryOp::kPow:
      return broadcast2(s, a, b, y, [](A u, B v) {
        return static_cast<R>(std::pow(static_cast<double>(u), static_cast<double>(v)));
      });
    case BinaryOp::kMin:
      return broadcast2(s, a, b, y, [](A u, B v) { return static_cast<R>(v < u ? v : u); });
    case BinaryOp::kMax:
      return broadcast2(s, a, b, y, [](A u, B v) { return static_cast<R>(u < v ? v : u); });
    case BinaryOp::kEqual:
      return broadcast2(s, a, b, y, [](A u, B v) { return static_cast<R>(u == v); });
    case BinaryOp::kGreater:
      return broadcast2(s, a, b, y, [](A u, B v) { return static_cast<R>(u > v); });
    case BinaryOp::kLess:
      return broadcast2(s, a, b, y, [](A u, B v) { return static_cast<R>(u < v); });
    case BinaryOp::kAnd:
      return broadcast2(s, a, b, y, [](A u, B v) { return static_cast<R>(u && v); });
  }
}

// Pow may mix operand types (float base, integer exponent, ...); the result
// has the base's type.
template <class A, class B>
void power(const BroadcastShape& s, const A* a, const B* b, A* y) {
  broadcast2(s, a, b, y, [](A u, B v) {
    return static_cast<A>(std::pow(static_cast<double>(u), static_cast<double>(v)));
  });
}

// y = condition ? x : other, operands in stride slots 0, 1, 2.
// The rows with the common inner strides (each 0 or 1) get a loop of their
// own with the strides as constants, which vectorises; the result is the
// same selection.
template <class T>
void where(const BroadcastShape& s, const bool* condition, const T* x, const T* other, T* y) {
  const int64_t n = inner_dim(s);
  const int64_t sc = inner_stride(s, 0);
  const int64_t sx = inner_stride(s, 1);
  const int64_t so = inner_stride(s, 2);
  T* out = y;
  auto rows = [&](auto csc, auto csx, auto cso) {
    for_each_row<3>(s, [&](const int64_t* off) {
      const bool* c = condition + off[0];
      const T* a = x + off[1];
      const T* b = other + off[2];
      for (int64_t i = 0; i < n; ++i) {
        // A bool is 0 or 1: read as a byte, the select is a vector blend.
        const unsigned char ci = reinterpret_cast<const unsigned char*>(c)[i * csc];
        const T ai = a[i * csx];  // both read: a select, not a branch
        const T bi = b[i * cso];
        out[i] = ci != 0 ? ai : bi;
      }
      out += n;
    });
  };
  using Zero = std::integral_constant<int64_t, 0>;
  using One = std::integral_constant<int64_t, 1>;
  if (sc == 1 && sx == 1 && so == 1) return rows(One{}, One{}, One{});
  if (sc == 1 && sx == 0 && so == 1) return rows(One{}, Zero{}, One{});
  if (sc == 1 && sx == 1 && so == 0) return rows(One{}, One{}, Zero{});
  if (sc == 0 && sx == 1 && so == 1) return rows(Zero{}, One{}, One{});
  rows(sc, sx, so);
}

}  // namespace i2x::kernels
