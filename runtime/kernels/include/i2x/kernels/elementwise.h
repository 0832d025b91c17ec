// Unary elementwise kernels and Cast over contiguous buffers. In place
// (x == y) is allowed.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>

namespace i2x::kernels {

enum class UnaryOp {
  kIdentity,
  kNeg,
  kAbs,
  kSqrt,
  kExp,
  kLog,
  kSin,
  kCos,
  kTanh,
  kAtan,
  kSigmoid,
  kRelu,
  kLeakyRelu,  // alpha
  kClip,       // alpha = min, beta = max
  kNot,
};

template <class T, class Fn>
void map(const T* x, T* y, int64_t n, Fn fn) {
  for (int64_t i = 0; i < n; ++i) y[i] = fn(x[i]);
}

// `alpha` and `beta` carry LeakyRelu's slope and Clip's bounds.
template <class T>
void unary(UnaryOp op, const T* x, T* y, int64_t n, T alpha = T{}, T beta = T{}) {
  switch (op) {
    case UnaryOp::kIdentity:
      return map(x, y, n, [](T v) { return v; });
    case UnaryOp::kNeg:
      return map(x, y, n, [](T v) { return static_cast<T>(-v); });
    case UnaryOp::kAbs:
      return map(x, y, n, [](T v) { return v < T{} ? static_cast<T>(-v) : v; });
    case UnaryOp::kSqrt:
      return map(x, y, n, [](T v) { return static_cast<T>(std::sqrt(v)); });
    case UnaryOp::kExp:
      return map(x, y, n, [](T v) { return static_cast<T>(std::exp(v)); });
    case UnaryOp::kLog:
      return map(x, y, n, [](T v) { return static_cast<T>(std::log(v)); });
    case UnaryOp::kSin:
      return map(x, y, n, [](T v) { return static_cast<T>(std::sin(v)); });
    case UnaryOp::kCos:
      return map(x, y, n, [](T v) { return static_cast<T>(std::cos(v)); });
    case UnaryOp::kTanh:
      return map(x, y, n, [](T v) { return static_cast<T>(std::tanh(v)); });
    case UnaryOp::kAtan:
      return map(x, y, n, [](T v) { return static_cast<T>(std::atan(v)); });
    case UnaryOp::kSigmoid:
      return map(x, y, n, [](T v) { return static_cast<T>(T{1} / (T{1} + std::exp(-v))); });
    case UnaryOp::kRelu:
      return map(x, y, n, [](T v) { return v > T{} ? v : T{}; });
    case UnaryOp::kLeakyRelu:
      return map(x, y, n, [alpha](T v) { return v >= T{} ? v : static_cast<T>(v * alpha); });
    case UnaryOp::kClip:
      return map(x, y, n, [alpha, beta](T v) { return v < alpha ? alpha : (v > beta ? beta : v); });
    case UnaryOp::kNot:
      return map(x, y, n, [](T v) { return static_cast<T>(!v); });
  }
}

// Saturating conversion: a float out of the target's range (or NaN) never
// reaches an undefined static_cast; NaN becomes 0.
template <class To, class From>
To convert(From v) {
  if constexpr (std::is_same_v<To, bool>) {
    return v != From{};
  } else if constexpr (std::is_floating_point_v<From> && std::is_integral_v<To>) {
    if (!(v == v)) return To{};
    if (v <= static_cast<From>(std::numeric_limits<To>::lowest())) {
      return std::numeric_limits<To>::lowest();
    }
    if (v >= static_cast<From>(std::numeric_limits<To>::max()))
      return std::numeric_limits<To>::max();
    return static_cast<To>(v);
  } else {
    return static_cast<To>(v);
  }
}

template <class From, class To>
void cast(const From* x, To* y, int64_t n) {
  for (int64_t i = 0; i < n; ++i) y[i] = convert<To>(x[i]);
}

}  // namespace i2x::kernels
