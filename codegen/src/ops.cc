#include "i2x/codegen/ops.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <set>

#include "i2x/kernels/binary.h"
#include "i2x/kernels/copy.h"
#include "i2x/kernels/elementwise.h"
#include "i2x/kernels/gather.h"
#include "i2x/kernels/layer_norm.h"
#include "i2x/kernels/matmul.h"
#include "i2x/kernels/reduce.h"
#include "i2x/kernels/softmax.h"
#include "i2x/kernels/topk.h"

namespace i2x::codegen {
namespace k = i2x::kernels;
namespace {

using Shape = std::vector<int64_t>;
using Ins = std::vector<const void*>;
using Outs = std::vector<void*>;
using Strings = std::vector<std::string>;

[[noreturn]] void fail(const Node& n, const std::string& why) {
  throw GenerationError(fmt::format("node '{}' ({}): {}", n.name, n.op, why));
}

const Tensor& input(const Graph& g, const Node& n, size_t i) {
  if (i >= n.inputs.size() || n.inputs[i] < 0) fail(n, fmt::format("input {} is missing", i));
  return g.at(n.inputs[i]);
}

bool has_input(const Node& n, size_t i) { return i < n.inputs.size() && n.inputs[i] >= 0; }

Tensor& output(Graph& g, const Node& n, size_t i, DType dtype, Shape shape) {
  if (i >= n.outputs.size() || n.outputs[i] < 0) fail(n, fmt::format("output {} is missing", i));
  Tensor& t = g.at(n.outputs[i]);
  t.dtype = dtype;
  t.shape = std::move(shape);
  t.shape_known = true;
  return t;
}

bool has_output(const Node& n, size_t i) { return i < n.outputs.size() && n.outputs[i] >= 0; }

std::vector<int64_t> constant_ints(const Graph& g, const Node& n, size_t i, const char* what) {
  const Tensor& t = input(g, n, i);
  if (!t.is_constant()) {
    fail(n, fmt::format("{} (input '{}') must be a constant at generation time", what, t.name));
  }
  return t.ints();
}

int64_t normalize_axis(const Node& n, int64_t axis, int64_t rank) {
  const int64_t a = axis < 0 ? axis + rank : axis;
  if (a < 0 || a >= rank) fail(n, fmt::format("axis {} is out of range for rank {}", axis, rank));
  return a;
}

int64_t product(const Shape& s, size_t begin, size_t end) {
  int64_t p = 1;
  for (size_t i = begin; i < end && i < s.size(); ++i) p *= s[i];
  return p;
}

Shape contiguous_strides(const Shape& s) {
  Shape strides(s.size(), 1);
  for (size_t i = s.size(); i-- > 1;) strides[i - 1] = strides[i] * s[i];
  return strides;
}

Shape broadcast(const Node& n, const std::vector<Shape>& shapes) {
  size_t rank = 0;
  for (const auto& s : shapes) rank = std::max(rank, s.size());
  Shape out(rank, 1);
  for (const auto& s : shapes) {
    for (size_t i = 0; i < s.size(); ++i) {
      int64_t& o = out[rank - s.size() + i];
      const int64_t d = s[i];
      if (d == o || d == 1) continue;
      if (o == 1) {
        o = d;
        continue;
      }
      fail(n, fmt::format("shapes do not broadcast: {} against {}", shape_string(s),
                          shape_string(out)));
    }
  }
  return out;
}

// Strides of an operand of shape `s` read along `out` (right-aligned, 0 where
// broadcast).
Shape broadcast_strides(const Shape& s, const Shape& out) {
  Shape strides(out.size(), 0);
  const Shape own = contiguous_strides(s);
  for (size_t i = 0; i < s.size(); ++i) {
    const size_t o = out.size() - s.size() + i;
    strides[o] = s[i] == 1 ? 0 : own[i];
  }
  return strides;
}

// Drops unit dimensions and merges neighbours every operand walks
// contiguously, so most walks end up rank 1 or 2.
k::BroadcastShape make_walk(const Node& n, const Shape& dims, const std::vector<Shape>& strides) {
  Shape d;
  std::vector<Shape> s(strides.size());
  for (size_t i = 0; i < dims.size(); ++i) {
    if (dims[i] == 1) continue;
    bool merge = !d.empty();
    for (size_t o = 0; merge && o < strides.size(); ++o) {
      merge = s[o].back() == strides[o][i] * dims[i];
    }
    if (merge) {
      d.back() *= dims[i];
      for (size_t o = 0; o < strides.size(); ++o) s[o].back() = strides[o][i];
    } else {
      d.push_back(dims[i]);
      for (size_t o = 0; o < strides.size(); ++o) s[o].push_back(strides[o][i]);
    }
  }
  if (d.size() > static_cast<size_t>(k::kMaxRank)) {
    fail(n, fmt::format("needs a walk of rank {} (at most {} supported)", d.size(), k::kMaxRank));
  }
  k::BroadcastShape w;
  w.rank = static_cast<int>(d.size());
  for (size_t i = 0; i < d.size(); ++i) {
    w.dims[i] = d[i];
    for (size_t o = 0; o < strides.size(); ++o) w.strides[o][i] = s[o][i];
  }
  return w;
}

std::string ints_literal(const int64_t* v, int count) {
  std::vector<int64_t> values(v, v + count);
  return fmt::format("{{{}}}", fmt::join(values, ", "));
}

std::string walk_literal(const k::BroadcastShape& w) {
  return fmt::format("i2x::kernels::BroadcastShape{{{}, {}, {{{}, {}, {}}}}}", w.rank,
                     ints_literal(w.dims, w.rank), ints_literal(w.strides[0], w.rank),
                     ints_literal(w.strides[1], w.rank), ints_literal(w.strides[2], w.rank));
}

// An exact C++ literal of `v` as type `t`.
std::string value_literal(DType t, double v) {
  const std::string type = dtype_cpp_type(t);
  if (t == DType::kFloat || t == DType::kDouble) {
    if (std::isnan(v)) return fmt::format("std::numeric_limits<{}>::quiet_NaN()", type);
    if (std::isinf(v)) {
      return fmt::format("{}std::numeric_limits<{}>::infinity()", v < 0 ? "-" : "", type);
    }
    return fmt::format("static_cast<{}>({:a})", type,
                       t == DType::kFloat ? static_cast<double>(static_cast<float>(v)) : v);
  }
  if (t == DType::kBool) return v != 0 ? "true" : "false";
  return fmt::format("static_cast<{}>({}LL)", type, static_cast<long long>(v));
}

std::string t1(DType a) { return dtype_cpp_type(a); }

template <class T>
const T* cin(const Ins& in, size_t i) {
  return static_cast<const T*>(in[i]);
}
template <class T>
T* cout_(const Outs& out, size_t i) {
  return static_cast<T*>(out[i]);
}

// ---- elementwise -----------------------------------------------------------

const std::map<std::string, std::pair<k::UnaryOp, const char*>>& unary_ops() {
  static const std::map<std::string, std::pair<k::UnaryOp, const char*>> ops = {
      {"Neg", {k::UnaryOp::kNeg, "kNeg"}},    {"Abs", {k::UnaryOp::kAbs, "kAbs"}},
      {"Sqrt", {k::UnaryOp::kSqrt, "kSqrt"}}, {"Exp", {k::UnaryOp::kExp, "kExp"}},
      {"Log", {k::UnaryOp::kLog, "kLog"}},    {"Sin", {k::UnaryOp::kSin, "kSin"}},
      {"Cos", {k::UnaryOp::kCos, "kCos"}},    {"Tanh", {k::UnaryOp::kTanh, "kTanh"}},
      {"Atan", {k::UnaryOp::kAtan, "kAtan"}}, {"Sigmoid", {k::UnaryOp::kSigmoid, "kSigmoid"}},
      {"Relu", {k::UnaryOp::kRelu, "kRelu"}}, {"LeakyRelu", {k::UnaryOp::kLeakyRelu, "kLeakyRelu"}},
      {"Clip", {k::UnaryOp::kClip, "kClip"}}, {"Not", {k::UnaryOp::kNot, "kNot"}},
  };
  return ops;
}

bool is_float(DType t) { return t == DType::kFloat || t == DType::kDouble; }

void lower_unary(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const auto [op, op_name] = unary_ops().at(n.op);
  const DType t = x.dtype;
  const bool float_only = op != k::UnaryOp::kNeg && op != k::UnaryOp::kAbs &&
                          op != k::UnaryOp::kClip && op != k::UnaryOp::kRelu &&
                          op != k::UnaryOp::kNot;
  if (float_only && !is_float(t)) fail(n, "needs a float input, got " + dtype_name(t));
  if (op == k::UnaryOp::kNot && t != DType::kBool) fail(n, "needs a bool input");
  double alpha = 0.0;
  double beta = 0.0;
  if (op == k::UnaryOp::kLeakyRelu) alpha = n.attr_f("alpha", 0.01f);
  if (op == k::UnaryOp::kClip) {
    dispatch(t, [&](auto v) {
      using T = decltype(v);
      alpha = static_cast<double>(std::numeric_limits<T>::lowest());
      beta = static_cast<double>(std::numeric_limits<T>::max());
    });
    if (g.opset < 11) {
      alpha = n.attr_f("min", static_cast<float>(alpha));
      beta = n.attr_f("max", static_cast<float>(beta));
    } else {
      for (size_t i : {size_t{1}, size_t{2}}) {
        if (!has_input(n, i)) continue;
        const Tensor& bound = input(g, n, i);
        if (!bound.is_constant()) fail(n, "bound '" + bound.name + "' must be constant");
        (i == 1 ? alpha : beta) = bound.reals().at(0);
      }
    }
  }
  const int64_t count = x.elements();
  output(g, n, 0, t, x.shape);
  n.call.in_place_ok = true;
  const std::string type = t1(t);
  const std::string a = value_literal(t, alpha);
  const std::string b = value_literal(t, beta);
  n.call.emit = [=, op_name = std::string(op_name)](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::unary<{}>(i2x::kernels::UnaryOp::{}, {}, {}, {}, {}, {});",
                       type, op_name, in[0], out[0], count, a, b);
  };
  n.call.host = [=, op = op](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      using T = decltype(v);
      k::unary<T>(op, cin<T>(in, 0), cout_<T>(out, 0), count, static_cast<T>(alpha),
                  static_cast<T>(beta));
    });
  };
}

const std::map<std::string, std::pair<k::BinaryOp, const char*>>& binary_ops() {
  static const std::map<std::string, std::pair<k::BinaryOp, const char*>> ops = {
      {"Add", {k::BinaryOp::kAdd, "kAdd"}},
      {"Sub", {k::BinaryOp::kSub, "kSub"}},
      {"Mul", {k::BinaryOp::kMul, "kMul"}},
      {"Div", {k::BinaryOp::kDiv, "kDiv"}},
      {"Pow", {k::BinaryOp::kPow, "kPow"}},
      {"Min", {k::BinaryOp::kMin, "kMin"}},
      {"Max", {k::BinaryOp::kMax, "kMax"}},
      {"Equal", {k::BinaryOp::kEqual, "kEqual"}},
      {"Greater", {k::BinaryOp::kGreater, "kGreater"}},
      {"Less", {k::BinaryOp::kLess, "kLess"}},
      {"And", {k::BinaryOp::kAnd, "kAnd"}},
  };
  return ops;
}

template <class Fn>
void pow_type(DType t, Fn&& fn) {
  switch (t) {
    case DType::kFloat:
      return fn(float{});
    case DType::kDouble:
      return fn(double{});
    case DType::kInt32:
      return fn(int32_t{});
    case DType::kInt64:
      return fn(int64_t{});
    case DType::kUint32:
      return fn(uint32_t{});
    case DType::kUint64:
      return fn(uint64_t{});
    default:
      throw GenerationError("Pow of " + dtype_name(t) + " is not supported");
  }
}

template <class Fn>
void pow_types(DType a, DType b, Fn&& fn) {
  pow_type(a, [&](auto va) { pow_type(b, [&](auto vb) { fn(va, vb); }); });
}

// Min and Max take any number of inputs: the output is folded pairwise, in
// place, over the broadcast of all of them.
void lower_binary(Graph& g, Node& n) {
  const auto [op, op_name] = binary_ops().at(n.op);
  std::vector<Shape> shapes;
  std::vector<DType> types;
  for (size_t i = 0; i < n.inputs.size(); ++i) {
    shapes.push_back(input(g, n, i).shape);
    types.push_back(input(g, n, i).dtype);
  }
  const bool variadic = op == k::BinaryOp::kMin || op == k::BinaryOp::kMax;
  if (n.inputs.empty() || (!variadic && n.inputs.size() != 2)) fail(n, "wrong number of inputs");
  const bool compare =
      op == k::BinaryOp::kEqual || op == k::BinaryOp::kGreater || op == k::BinaryOp::kLess;
  if (op == k::BinaryOp::kPow) {
    pow_types(types[0], types[1], [](auto, auto) {});
  } else {
    for (DType t : types) {
      if (t != types[0]) fail(n, "inputs differ in dtype");
    }
  }
  if (op == k::BinaryOp::kAnd && types[0] != DType::kBool) fail(n, "needs bool inputs");
  const Shape out_shape = broadcast(n, shapes);
  const DType out_type = compare ? DType::kBool : types[0];
  output(g, n, 0, out_type, out_shape);
  const int64_t count = product(out_shape, 0, out_shape.size());
  const Shape own = contiguous_strides(out_shape);
  if (n.inputs.size() == 1) {
    n.call.emit = [=](const Strings& in, const Strings& out) {
      return fmt::format("i2x::kernels::unary<{}>(i2x::kernels::UnaryOp::kIdentity, {}, {}, {});",
                         t1(out_type), in[0], out[0], count);
    };
    n.call.host = [=](const Ins& in, const Outs& out) {
      std::memcpy(out[0], in[0], static_cast<size_t>(count) * dtype_size(out_type));
    };
    return;
  }
  std::vector<k::BroadcastShape> walks;
  walks.push_back(make_walk(
      n, out_shape,
      {broadcast_strides(shapes[0], out_shape), broadcast_strides(shapes[1], out_shape), own}));
  for (size_t i = 2; i < shapes.size(); ++i) {
    walks.push_back(make_walk(n, out_shape, {own, broadcast_strides(shapes[i], out_shape), own}));
  }
  n.call.in_place_ok = shapes[0] == out_shape && types[0] == out_type;
  const DType ta = types[0];
  const DType tb = types[1];
  n.call.emit = [=, op_name = std::string(op_name)](const Strings& in, const Strings& out) {
    if (op_name == "kPow") {
      return fmt::format("i2x::kernels::power<{}, {}>({}, {}, {}, {});", t1(ta), t1(tb),
                         walk_literal(walks[0]), in[0], in[1], out[0]);
    }
    std::string code;
    for (size_t w = 0; w < walks.size(); ++w) {
      code += fmt::format(
          "i2x::kernels::binary<{}, {}, {}>(i2x::kernels::BinaryOp::{}, {}, {}, {}, {});\n", t1(ta),
          t1(tb), t1(out_type), op_name, walk_literal(walks[w]), w == 0 ? in[0] : out[0],
          in[w == 0 ? 1 : w + 1], out[0]);
    }
    return code;
  };
  // Host instantiations stay few: same-typed operands (a bool result for
  // comparisons), plus Pow's mixed numeric pairs.
  n.call.host = [=, op = op](const Ins& in, const Outs& out) {
    if (op == k::BinaryOp::kPow) {
      pow_types(ta, tb, [&](auto va, auto vb) {
        using A = decltype(va);
        using B = decltype(vb);
        k::power<A, B>(walks[0], cin<A>(in, 0), cin<B>(in, 1), cout_<A>(out, 0));
      });
      return;
    }
    dispatch(ta, [&](auto va) {
      using A = decltype(va);
      if (compare) {
        k::binary<A, A, bool>(op, walks[0], cin<A>(in, 0), cin<A>(in, 1), cout_<bool>(out, 0));
        return;
      }
      k::binary<A, A, A>(op, walks[0], cin<A>(in, 0), cin<A>(in, 1), cout_<A>(out, 0));
      for (size_t w = 1; w < walks.size(); ++w) {
        k::binary<A, A, A>(op, walks[w], cout_<A>(out, 0), cin<A>(in, w + 1), cout_<A>(out, 0));
      }
    });
  };
}

void lower_where(Graph& g, Node& n) {
  const Tensor& c = input(g, n, 0);
  const Tensor& x = input(g, n, 1);
  const Tensor& y = input(g, n, 2);
  if (c.dtype != DType::kBool) fail(n, "condition must be bool");
  if (x.dtype != y.dtype) fail(n, "X and Y differ in dtype");
  const Shape out_shape = broadcast(n, {c.shape, x.shape, y.shape});
  const DType t = x.dtype;
  output(g, n, 0, t, out_shape);
  const auto walk =
      make_walk(n, out_shape,
                {broadcast_strides(c.shape, out_shape), broadcast_strides(x.shape, out_shape),
                 broadcast_strides(y.shape, out_shape)});
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::where<{}>({}, {}, {}, {}, {});", t1(t), walk_literal(walk),
                       in[0], in[1], in[2], out[0]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      using T = decltype(v);
      k::where<T>(walk, cin<bool>(in, 0), cin<T>(in, 1), cin<T>(in, 2), cout_<T>(out, 0));
    });
  };
}

void lower_cast(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const DType from = x.dtype;
  const DType to = static_cast<DType>(n.attr_i("to", 0));
  if (!is_supported(to)) fail(n, fmt::format("cast to unsupported dtype {}", static_cast<int>(to)));
  const int64_t count = x.elements();
  output(g, n, 0, to, x.shape);
  n.call.in_place_ok = from == to;
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::cast<{}, {}>({}, {}, {});", t1(from), t1(to), in[0], out[0],
                       count);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(from, [&](auto vf) {
      dispatch(to, [&](auto vt) {
        using F = decltype(vf);
        using T = decltype(vt);
        k::cast<F, T>(cin<F>(in, 0), cout_<T>(out, 0), count);
      });
    });
  };
}

// ---- matrix products ---------------------------------------------------------

std::string matmul_literal(const k::MatMulShape& s) {
  return fmt::format("i2x::kernels::MatMulShape{{{}, {}, {}, {}, {}, {}, {}}}",
                     walk_literal(s.batch), s.m, s.k, s.n, s.transpose_a, s.transpose_b,
                     value_literal(DType::kFloat, s.alpha));
}

const char* activation_name(k::Activation a) {
  switch (a) {
    case k::Activation::kNone:
      return "kNone";
    case k::Activation::kRelu:
      return "kRelu";
    case k::Activation::kLeakyRelu:
      return "kLeakyRelu";
    case k::Activation::kSigmoid:
      return "kSigmoid";
    case k::Activation::kTanh:
      return "kTanh";
  }
  return "kNone";
}

// The bias operand (input index `bias_input`, or none) and the activation
// are the epilogue; MatMul, Gemm and the fused I2xMatMul share this tail.
void finish_matmul(Graph& g, Node& n, const k::MatMulShape& shape, int bias_input, int64_t bias_row,
                   int64_t bias_col, float beta, k::Activation act, float act_alpha) {
  n.call.emit = [=](const Strings& in, const Strings& out) {
    const std::string epilogue = fmt::format(
        "i2x::kernels::MatMulEpilogue{{{}, {}, {}, {}, i2x::kernels::Activation::{}, {}}}",
        bias_input >= 0 ? in[static_cast<size_t>(bias_input)] : "nullptr", bias_row, bias_col,
        value_literal(DType::kFloat, beta), activation_name(act),
        value_literal(DType::kFloat, act_alpha));
    return fmt::format("i2x::kernels::matmul({}, {}, {}, {}, {});", matmul_literal(shape), in[0],
                       in[1], out[0], epilogue);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    k::MatMulEpilogue e;
    e.bias = bias_input >= 0 ? cin<float>(in, static_cast<size_t>(bias_input)) : nullptr;
    e.row_stride = bias_row;
    e.column_stride = bias_col;
    e.beta = beta;
    e.activation = act;
    e.activation_alpha = act_alpha;
    k::matmul(shape, cin<float>(in, 0), cin<float>(in, 1), cout_<float>(out, 0), e);
  };
  (void)g;
}

// Strides of a bias of shape `bias` added to an [m, n] product.
std::pair<int64_t, int64_t> bias_strides(const Node& n, const Shape& bias, int64_t m,
                                         int64_t cols) {
  const Shape b = broadcast_strides(bias, {m, cols});
  if (broadcast(n, {bias, {m, cols}}) != Shape{m, cols})
    fail(n, "bias does not broadcast to the product");
  return {b[0], b[1]};
}

void lower_matmul(Graph& g, Node& n) {
  const Tensor& a = input(g, n, 0);
  const Tensor& b = input(g, n, 1);
  if (a.dtype != DType::kFloat || b.dtype != DType::kFloat) fail(n, "supports float inputs only");
  Shape sa = a.shape;
  Shape sb = b.shape;
  if (sa.empty() || sb.empty()) fail(n, "scalar operands are not allowed");
  const bool a_vector = sa.size() == 1;
  const bool b_vector = sb.size() == 1;
  if (a_vector) sa.insert(sa.begin(), 1);
  if (b_vector) sb.push_back(1);
  const int64_t m = sa[sa.size() - 2];
  const int64_t kk = sa.back();
  const int64_t cols = sb.back();
  if (sb[sb.size() - 2] != kk) {
    fail(n, fmt::format("inner dimensions differ: {} x {}", shape_string(a.shape),
                        shape_string(b.shape)));
  }
  const Shape batch_a(sa.begin(), sa.end() - 2);
  const Shape batch_b(sb.begin(), sb.end() - 2);
  const Shape batch = broadcast(n, {batch_a, batch_b});
  Shape out = batch;
  if (!a_vector) out.push_back(m);
  if (!b_vector) out.push_back(cols);
  output(g, n, 0, DType::kFloat, out);
  k::MatMulShape shape;
  Shape strides_a = broadcast_strides(batch_a, batch);
  Shape strides_b = broadcast_strides(batch_b, batch);
  for (auto& s : strides_a) s *= m * kk;
  for (auto& s : strides_b) s *= kk * cols;
  shape.batch = make_walk(n, batch, {strides_a, strides_b, Shape(batch.size(), 0)});
  shape.m = m;
  shape.k = kk;
  shape.n = cols;
  k::Activation act = k::Activation::kNone;
  float act_alpha = 0.01f;
  int bias = -1;
  int64_t row = 0;
  int64_t col = 0;
  if (n.op == "I2xMatMul") {  // fused by the generator: MatMul + Add(bias) [+ activation]
    act = static_cast<k::Activation>(n.attr_i("activation", 0));
    act_alpha = n.attr_f("activation_alpha", 0.01f);
    if (has_input(n, 2)) {
      bias = 2;
      std::tie(row, col) = bias_strides(n, input(g, n, 2).shape, m, cols);
    }
  }
  finish_matmul(g, n, shape, bias, row, col, 1.0f, act, act_alpha);
}

void lower_gemm(Graph& g, Node& n) {
  const Tensor& a = input(g, n, 0);
  const Tensor& b = input(g, n, 1);
  if (a.dtype != DType::kFloat || b.dtype != DType::kFloat) fail(n, "supports float inputs only");
  if (a.shape.size() != 2 || b.shape.size() != 2) fail(n, "A and B must be 2-D");
  k::MatMulShape shape;
  shape.transpose_a = n.attr_i("transA", 0) != 0;
  shape.transpose_b = n.attr_i("transB", 0) != 0;
  shape.alpha = n.attr_f("alpha", 1.0f);
  shape.m = shape.transpose_a ? a.shape[1] : a.shape[0];
  shape.k = shape.transpose_a ? a.shape[0] : a.shape[1];
  shape.n = shape.transpose_b ? b.shape[0] : b.shape[1];
  const int64_t kb = shape.transpose_b ? b.shape[1] : b.shape[0];
  if (kb != shape.k) fail(n, "inner dimensions differ");
  output(g, n, 0, DType::kFloat, {shape.m, shape.n});
  int bias = -1;
  int64_t row = 0;
  int64_t col = 0;
  if (has_input(n, 2)) {
    bias = 2;
    std::tie(row, col) = bias_strides(n, input(g, n, 2).shape, shape.m, shape.n);
  }
  k::Activation act = static_cast<k::Activation>(n.attr_i("activation", 0));
  finish_matmul(g, n, shape, bias, row, col, n.attr_f("beta", 1.0f), act,
                n.attr_f("activation_alpha", 0.01f));
}

// ---- normalisation and reductions -------------------------------------------

void lower_softmax(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  if (x.dtype != DType::kFloat) fail(n, "supports float only");
  const int64_t rank = static_cast<int64_t>(x.shape.size());
  const DType t = x.dtype;
  int64_t outer = 0;
  int64_t axis_len = 0;
  int64_t inner = 0;
  if (rank == 0) fail(n, "needs rank >= 1");
  if (g.opset < 13) {  // the input is coerced to 2-D at `axis`
    const int64_t axis = normalize_axis(n, n.attr_i("axis", 1), rank);
    outer = product(x.shape, 0, static_cast<size_t>(axis));
    axis_len = product(x.shape, static_cast<size_t>(axis), x.shape.size());
    inner = 1;
  } else {
    const int64_t axis = normalize_axis(n, n.attr_i("axis", -1), rank);
    outer = product(x.shape, 0, static_cast<size_t>(axis));
    axis_len = x.shape[static_cast<size_t>(axis)];
    inner = product(x.shape, static_cast<size_t>(axis) + 1, x.shape.size());
  }
  output(g, n, 0, t, x.shape);
  n.call.in_place_ok = true;
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::softmax<float>({}, {}, {}, {}, {});", outer, axis_len, inner,
                       in[0], out[0]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    k::softmax<float>(outer, axis_len, inner, cin<float>(in, 0), cout_<float>(out, 0));
  };
}

void lower_layer_norm(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const Tensor& scale = input(g, n, 1);
  if (x.dtype != DType::kFloat) fail(n, "supports float only");
  const int64_t rank = static_cast<int64_t>(x.shape.size());
  const int64_t axis = normalize_axis(n, n.attr_i("axis", -1), rank);
  const int64_t outer = product(x.shape, 0, static_cast<size_t>(axis));
  const int64_t inner = product(x.shape, static_cast<size_t>(axis), x.shape.size());
  if (scale.elements() != inner) fail(n, "Scale must hold one value per normalised element");
  const bool bias = has_input(n, 2);
  if (bias && input(g, n, 2).elements() != inner)
    fail(n, "B must hold one value per normalised element");
  const float epsilon = n.attr_f("epsilon", 1e-5f);
  output(g, n, 0, DType::kFloat, x.shape);
  Shape stats_shape = x.shape;
  for (size_t i = static_cast<size_t>(axis); i < stats_shape.size(); ++i) stats_shape[i] = 1;
  const bool mean = has_output(n, 1);
  const bool inv = has_output(n, 2);
  if (mean) output(g, n, 1, DType::kFloat, stats_shape);
  if (inv) output(g, n, 2, DType::kFloat, stats_shape);
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::layer_norm<float>({}, {}, {}, {}, {}, {}, {}, {}, {});",
                       outer, inner, value_literal(DType::kFloat, epsilon), in[0], in[1],
                       bias ? in[2] : "nullptr", out[0], mean ? out[1] : "nullptr",
                       inv ? out[2] : "nullptr");
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    k::layer_norm<float>(outer, inner, epsilon, cin<float>(in, 0), cin<float>(in, 1),
                         bias ? cin<float>(in, 2) : nullptr, cout_<float>(out, 0),
                         mean ? cout_<float>(out, 1) : nullptr,
                         inv ? cout_<float>(out, 2) : nullptr);
  };
}

void lower_reduce(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const int64_t rank = static_cast<int64_t>(x.shape.size());
  const k::ReduceOp op = n.op == "ReduceSum"    ? k::ReduceOp::kSum
                         : n.op == "ReduceMean" ? k::ReduceOp::kMean
                                                : k::ReduceOp::kMax;
  const char* op_name = op == k::ReduceOp::kSum    ? "kSum"
                        : op == k::ReduceOp::kMean ? "kMean"
                                                   : "kMax";
  std::vector<int64_t> axes;
  const bool axes_as_input = n.op == "ReduceSum" ? g.opset >= 13 : g.opset >= 18;
  if (axes_as_input) {
    if (has_input(n, 1)) axes = constant_ints(g, n, 1, "axes");
  } else {
    axes = n.attr_ints("axes");
  }
  const bool keepdims = n.attr_i("keepdims", 1) != 0;
  const DType t = x.dtype;
  if (axes.empty() && n.attr_i("noop_with_empty_axes", 0) != 0) {
    output(g, n, 0, t, x.shape);
    n.call.alias = true;
    return;
  }
  std::vector<bool> reduced(static_cast<size_t>(rank), axes.empty());
  for (int64_t a : axes) reduced[static_cast<size_t>(normalize_axis(n, a, rank))] = true;
  const Shape strides = contiguous_strides(x.shape);
  Shape out_shape;
  Shape kept_dims;
  Shape kept_strides;
  Shape red_dims;
  Shape red_strides;
  for (size_t i = 0; i < x.shape.size(); ++i) {
    if (reduced[i]) {
      if (keepdims) out_shape.push_back(1);
      red_dims.push_back(x.shape[i]);
      red_strides.push_back(strides[i]);
    } else {
      out_shape.push_back(x.shape[i]);
      kept_dims.push_back(x.shape[i]);
      kept_strides.push_back(strides[i]);
    }
  }
  output(g, n, 0, t, out_shape);
  k::ReduceShape s;
  s.kept = make_walk(n, kept_dims, {kept_strides});
  s.reduced = make_walk(n, red_dims, {red_strides});
  if (t == DType::kBool) fail(n, "bool reduction is not supported");
  n.call.emit = [=, op_name = std::string(op_name)](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::reduce<{}>(i2x::kernels::ReduceOp::{}, {{{}, {}}}, {}, {});",
                       t1(t), op_name, walk_literal(s.kept), walk_literal(s.reduced), in[0],
                       out[0]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      using T = decltype(v);
      if constexpr (!std::is_same_v<T, bool>) k::reduce<T>(op, s, cin<T>(in, 0), cout_<T>(out, 0));
    });
  };
}

void lower_argmax(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const int64_t rank = static_cast<int64_t>(x.shape.size());
  const int64_t axis = normalize_axis(n, n.attr_i("axis", 0), rank);
  const bool keepdims = n.attr_i("keepdims", 1) != 0;
  const bool last = n.attr_i("select_last_index", 0) != 0;
  const int64_t outer = product(x.shape, 0, static_cast<size_t>(axis));
  const int64_t len = x.shape[static_cast<size_t>(axis)];
  const int64_t inner = product(x.shape, static_cast<size_t>(axis) + 1, x.shape.size());
  Shape out_shape = x.shape;
  if (keepdims) {
    out_shape[static_cast<size_t>(axis)] = 1;
  } else {
    out_shape.erase(out_shape.begin() + axis);
  }
  const DType t = x.dtype;
  if (t == DType::kBool) fail(n, "bool input is not supported");
  output(g, n, 0, DType::kInt64, out_shape);
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::argmax<{}>({}, {}, {}, {}, {}, {});", t1(t), outer, len,
                       inner, last, in[0], out[0]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      using T = decltype(v);
      if constexpr (!std::is_same_v<T, bool>) {
        k::argmax<T>(outer, len, inner, last, cin<T>(in, 0), cout_<int64_t>(out, 0));
      }
    });
  };
}

void lower_topk(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const int64_t rank = static_cast<int64_t>(x.shape.size());
  const int64_t axis = normalize_axis(n, n.attr_i("axis", -1), rank);
  const int64_t count = g.opset >= 10 ? constant_ints(g, n, 1, "K").at(0) : n.attr_i("k", 1);
  const bool largest = n.attr_i("largest", 1) != 0;
  const int64_t outer = product(x.shape, 0, static_cast<size_t>(axis));
  const int64_t len = x.shape[static_cast<size_t>(axis)];
  const int64_t inner = product(x.shape, static_cast<size_t>(axis) + 1, x.shape.size());
  if (count < 0 || count > len) fail(n, fmt::format("K = {} is outside [0, {}]", count, len));
  Shape out_shape = x.shape;
  out_shape[static_cast<size_t>(axis)] = count;
  const DType t = x.dtype;
  if (t == DType::kBool) fail(n, "bool input is not supported");
  output(g, n, 0, t, out_shape);
  output(g, n, 1, DType::kInt64, out_shape);
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::topk<{}>({}, {}, {}, {}, {}, {}, {}, {});", t1(t), outer, len,
                       inner, count, largest, in[0], out[0], out[1]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      using T = decltype(v);
      if constexpr (!std::is_same_v<T, bool>) {
        k::topk<T>(outer, len, inner, count, largest, cin<T>(in, 0), cout_<T>(out, 0),
                   cout_<int64_t>(out, 1));
      }
    });
  };
}

// ---- indexing ----------------------------------------------------------------

void lower_gather(Graph& g, Node& n) {
  const Tensor& data = input(g, n, 0);
  const Tensor& indices = input(g, n, 1);
  if (indices.dtype != DType::kInt64 && indices.dtype != DType::kInt32)
    fail(n, "indices must be int32/int64");
  const int64_t rank = static_cast<int64_t>(data.shape.size());
  const int64_t axis = normalize_axis(n, n.attr_i("axis", 0), rank);
  const int64_t outer = product(data.shape, 0, static_cast<size_t>(axis));
  const int64_t len = data.shape[static_cast<size_t>(axis)];
  const int64_t inner = product(data.shape, static_cast<size_t>(axis) + 1, data.shape.size());
  const int64_t count = indices.elements();
  Shape out_shape(data.shape.begin(), data.shape.begin() + axis);
  out_shape.insert(out_shape.end(), indices.shape.begin(), indices.shape.end());
  out_shape.insert(out_shape.end(), data.shape.begin() + axis + 1, data.shape.end());
  const DType t = data.dtype;
  const DType ti = indices.dtype;
  output(g, n, 0, t, out_shape);
  n.call.counts_index_errors = true;
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::gather<{}, {}>({}, {}, {}, {}, {}, {}, {})", t1(t), t1(ti),
                       outer, len, inner, in[0], in[1], count, out[0]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      dispatch(ti, [&](auto vi) {
        using T = decltype(v);
        using I = decltype(vi);
        k::gather<T, I>(outer, len, inner, cin<T>(in, 0), cin<I>(in, 1), count, cout_<T>(out, 0));
      });
    });
  };
}

void lower_gather_elements(Graph& g, Node& n) {
  const Tensor& data = input(g, n, 0);
  const Tensor& indices = input(g, n, 1);
  if (indices.dtype != DType::kInt64 && indices.dtype != DType::kInt32)
    fail(n, "indices must be int32/int64");
  const int64_t rank = static_cast<int64_t>(data.shape.size());
  if (static_cast<int64_t>(indices.shape.size()) != rank)
    fail(n, "indices and data differ in rank");
  const int64_t axis = normalize_axis(n, n.attr_i("axis", 0), rank);
  Shape data_strides = contiguous_strides(data.shape);
  const int64_t axis_stride = data_strides[static_cast<size_t>(axis)];
  data_strides[static_cast<size_t>(axis)] = 0;
  for (int64_t d = 0; d < rank; ++d) {
    if (d != axis && indices.shape[static_cast<size_t>(d)] > data.shape[static_cast<size_t>(d)]) {
      fail(n, "indices exceed data along a non-gathered axis");
    }
  }
  const auto walk = make_walk(n, indices.shape, {data_strides, contiguous_strides(indices.shape)});
  const int64_t extent = data.shape[static_cast<size_t>(axis)];
  const DType t = data.dtype;
  const DType ti = indices.dtype;
  output(g, n, 0, t, indices.shape);
  n.call.counts_index_errors = true;
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::gather_elements<{}, {}>({}, {}, {}, {}, {}, {})", t1(t),
                       t1(ti), walk_literal(walk), extent, axis_stride, in[0], in[1], out[0]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      dispatch(ti, [&](auto vi) {
        using T = decltype(v);
        using I = decltype(vi);
        k::gather_elements<T, I>(walk, extent, axis_stride, cin<T>(in, 0), cin<I>(in, 1),
                                 cout_<T>(out, 0));
      });
    });
  };
}

// ---- data movement -----------------------------------------------------------

void strided_call(Graph& g, Node& n, const Tensor& x, const Shape& out_shape, const Shape& strides,
                  int64_t offset) {
  const DType t = x.dtype;
  output(g, n, 0, t, out_shape);
  const auto walk = make_walk(n, out_shape, {strides});
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::strided_copy<{}>({}, {}, {}, {});", t1(t), walk_literal(walk),
                       offset, in[0], out[0]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      using T = decltype(v);
      k::strided_copy<T>(walk, offset, cin<T>(in, 0), cout_<T>(out, 0));
    });
  };
}

void lower_transpose(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const size_t rank = x.shape.size();
  std::vector<int64_t> perm = n.attr_ints("perm");
  if (perm.empty()) {
    for (size_t i = 0; i < rank; ++i) perm.push_back(static_cast<int64_t>(rank - 1 - i));
  }
  if (perm.size() != rank) fail(n, "perm does not match the rank");
  const Shape in_strides = contiguous_strides(x.shape);
  Shape out_shape;
  Shape strides;
  std::vector<bool> seen(rank, false);
  for (int64_t p : perm) {
    const size_t a = static_cast<size_t>(normalize_axis(n, p, static_cast<int64_t>(rank)));
    if (seen[a]) fail(n, "perm repeats an axis");
    seen[a] = true;
    out_shape.push_back(x.shape[a]);
    strides.push_back(in_strides[a]);
  }
  strided_call(g, n, x, out_shape, strides, 0);
}

void lower_slice(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const int64_t rank = static_cast<int64_t>(x.shape.size());
  std::vector<int64_t> starts;
  std::vector<int64_t> ends;
  std::vector<int64_t> axes;
  std::vector<int64_t> steps;
  if (g.opset < 10) {
    starts = n.attr_ints("starts");
    ends = n.attr_ints("ends");
    axes = n.attr_ints("axes");
  } else {
    starts = constant_ints(g, n, 1, "starts");
    ends = constant_ints(g, n, 2, "ends");
    if (has_input(n, 3)) axes = constant_ints(g, n, 3, "axes");
    if (has_input(n, 4)) steps = constant_ints(g, n, 4, "steps");
  }
  if (axes.empty()) {
    for (size_t i = 0; i < starts.size(); ++i) axes.push_back(static_cast<int64_t>(i));
  }
  if (steps.empty()) steps.assign(starts.size(), 1);
  if (ends.size() != starts.size() || axes.size() != starts.size() ||
      steps.size() != starts.size()) {
    fail(n, "starts, ends, axes and steps differ in length");
  }
  Shape out_shape = x.shape;
  Shape strides = contiguous_strides(x.shape);
  const Shape in_strides = strides;
  int64_t offset = 0;
  for (size_t i = 0; i < starts.size(); ++i) {
    const size_t a = static_cast<size_t>(normalize_axis(n, axes[i], rank));
    const int64_t dim = x.shape[a];
    const int64_t step = steps[i];
    if (step == 0) fail(n, "step 0");
    auto clamp = [&](int64_t v, int64_t lo, int64_t hi) { return std::min(std::max(v, lo), hi); };
    int64_t start = starts[i] < 0 ? starts[i] + dim : starts[i];
    int64_t end = ends[i] < 0 ? ends[i] + dim : ends[i];
    if (step > 0) {
      start = clamp(start, 0, dim);
      end = clamp(end, 0, dim);
    } else {
      start = clamp(start, 0, dim - 1);
      end = clamp(end, -1, dim - 1);
    }
    const int64_t len = step > 0 ? std::max<int64_t>(0, (end - start + step - 1) / step)
                                 : std::max<int64_t>(0, (start - end - step - 1) / -step);
    out_shape[a] = len;
    strides[a] = in_strides[a] * step;
    if (len > 0) offset += start * in_strides[a];
  }
  strided_call(g, n, x, out_shape, strides, offset);
}

void lower_expand(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const Shape target = constant_ints(g, n, 1, "shape");
  const Shape out_shape = broadcast(n, {x.shape, target});
  strided_call(g, n, x, out_shape, broadcast_strides(x.shape, out_shape), 0);
}

// Tile is a strided copy over [repeat_0, dim_0, repeat_1, dim_1, ...] with
// stride 0 along each repeat.
void lower_tile(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const std::vector<int64_t> repeats = constant_ints(g, n, 1, "repeats");
  if (repeats.size() != x.shape.size()) fail(n, "repeats does not match the rank");
  const Shape in_strides = contiguous_strides(x.shape);
  Shape walk_dims;
  Shape walk_strides;
  Shape out_shape;
  for (size_t i = 0; i < repeats.size(); ++i) {
    if (repeats[i] < 0) fail(n, "negative repeat");
    walk_dims.push_back(repeats[i]);
    walk_strides.push_back(0);
    walk_dims.push_back(x.shape[i]);
    walk_strides.push_back(in_strides[i]);
    out_shape.push_back(repeats[i] * x.shape[i]);
  }
  const DType t = x.dtype;
  output(g, n, 0, t, out_shape);
  const auto walk = make_walk(n, walk_dims, {walk_strides});
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::strided_copy<{}>({}, 0, {}, {});", t1(t), walk_literal(walk),
                       in[0], out[0]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      using T = decltype(v);
      k::strided_copy<T>(walk, 0, cin<T>(in, 0), cout_<T>(out, 0));
    });
  };
}

void lower_concat(Graph& g, Node& n) {
  if (n.inputs.empty()) fail(n, "no inputs");
  const Tensor& first = input(g, n, 0);
  const int64_t rank = static_cast<int64_t>(first.shape.size());
  const int64_t axis = normalize_axis(n, n.attr_i("axis", 0), rank);
  Shape out_shape = first.shape;
  out_shape[static_cast<size_t>(axis)] = 0;
  std::vector<int64_t> parts;
  for (size_t i = 0; i < n.inputs.size(); ++i) {
    const Tensor& t = input(g, n, i);
    if (t.dtype != first.dtype || static_cast<int64_t>(t.shape.size()) != rank) {
      fail(n, "inputs differ in dtype or rank");
    }
    for (int64_t d = 0; d < rank; ++d) {
      if (d != axis && t.shape[static_cast<size_t>(d)] != first.shape[static_cast<size_t>(d)]) {
        fail(n, "inputs differ off the concatenation axis");
      }
    }
    out_shape[static_cast<size_t>(axis)] += t.shape[static_cast<size_t>(axis)];
    parts.push_back(product(t.shape, static_cast<size_t>(axis), t.shape.size()));
  }
  const int64_t outer = product(first.shape, 0, static_cast<size_t>(axis));
  const int64_t row = product(out_shape, static_cast<size_t>(axis), out_shape.size());
  const DType t = first.dtype;
  output(g, n, 0, t, out_shape);
  n.call.emit = [=](const Strings& in, const Strings& out) {
    std::string code;
    int64_t column = 0;
    for (size_t i = 0; i < parts.size(); ++i) {
      if (parts[i] > 0) {
        code += fmt::format("i2x::kernels::concat_part<{}>({}, {}, {}, {}, {}, {});\n", t1(t),
                            outer, parts[i], row, column, in[i], out[0]);
      }
      column += parts[i];
    }
    return code;
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      using T = decltype(v);
      int64_t column = 0;
      for (size_t i = 0; i < parts.size(); ++i) {
        if (parts[i] > 0)
          k::concat_part<T>(outer, parts[i], row, column, cin<T>(in, i), cout_<T>(out, 0));
        column += parts[i];
      }
    });
  };
}

// ---- views: the output is the input's bytes under a new shape -----------------

void alias_output(Graph& g, Node& n, const Shape& shape) {
  const Tensor& x = input(g, n, 0);
  if (product(shape, 0, shape.size()) != x.elements()) {
    fail(n, fmt::format("cannot view {} as {}", shape_string(x.shape), shape_string(shape)));
  }
  output(g, n, 0, x.dtype, shape);
  n.call.alias = true;
}

void lower_reshape(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  Shape target = g.opset < 5 ? n.attr_ints("shape") : constant_ints(g, n, 1, "shape");
  const bool allow_zero = n.attr_i("allowzero", 0) != 0;
  int64_t known = 1;
  int infer = -1;
  for (size_t i = 0; i < target.size(); ++i) {
    if (target[i] == 0 && !allow_zero) {
      if (i >= x.shape.size()) fail(n, "0 in shape refers past the input's rank");
      target[i] = x.shape[i];
    }
    if (target[i] == -1) {
      if (infer >= 0) fail(n, "more than one -1 in shape");
      infer = static_cast<int>(i);
    } else {
      known *= target[i];
    }
  }
  if (infer >= 0) {
    if (known == 0 || x.elements() % known != 0) fail(n, "cannot infer the -1 dimension");
    target[static_cast<size_t>(infer)] = x.elements() / known;
  }
  alias_output(g, n, target);
}

void lower_flatten(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const int64_t rank = static_cast<int64_t>(x.shape.size());
  int64_t axis = n.attr_i("axis", 1);
  if (axis < 0) axis += rank;
  if (axis < 0 || axis > rank) fail(n, "axis out of range");
  alias_output(g, n,
               {product(x.shape, 0, static_cast<size_t>(axis)),
                product(x.shape, static_cast<size_t>(axis), x.shape.size())});
}

std::vector<int64_t> axes_of(Graph& g, Node& n) {
  if (g.opset >= 13)
    return has_input(n, 1) ? constant_ints(g, n, 1, "axes") : std::vector<int64_t>{};
  return n.attr_ints("axes");
}

void lower_squeeze(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const int64_t rank = static_cast<int64_t>(x.shape.size());
  const std::vector<int64_t> axes = axes_of(g, n);
  std::vector<bool> drop(static_cast<size_t>(rank), false);
  for (int64_t a : axes) {
    const size_t i = static_cast<size_t>(normalize_axis(n, a, rank));
    if (x.shape[i] != 1) fail(n, fmt::format("cannot squeeze axis {} of size {}", a, x.shape[i]));
    drop[i] = true;
  }
  Shape out;
  for (size_t i = 0; i < x.shape.size(); ++i) {
    const bool squeeze = axes.empty() ? x.shape[i] == 1 : drop[i];
    if (!squeeze) out.push_back(x.shape[i]);
  }
  alias_output(g, n, out);
}

void lower_unsqueeze(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const std::vector<int64_t> axes = axes_of(g, n);
  const int64_t rank = static_cast<int64_t>(x.shape.size() + axes.size());
  std::vector<bool> inserted(static_cast<size_t>(rank), false);
  for (int64_t a : axes) {
    const size_t i = static_cast<size_t>(normalize_axis(n, a, rank));
    if (inserted[i]) fail(n, "axes repeat");
    inserted[i] = true;
  }
  Shape out;
  size_t next = 0;
  for (size_t i = 0; i < static_cast<size_t>(rank); ++i)
    out.push_back(inserted[i] ? 1 : x.shape[next++]);
  alias_output(g, n, out);
}

// ---- shape computations: always folded ----------------------------------------

template <class T>
void set_constant(Graph& g, Node& n, size_t i, DType t, Shape shape, const std::vector<T>& values) {
  Tensor& out = output(g, n, i, t, std::move(shape));
  out.kind = TensorKind::kConstant;
  out.data.resize(values.size() * sizeof(T));
  if (!values.empty()) std::memcpy(out.data.data(), values.data(), out.data.size());
}

void lower_constant(Graph& g, Node& n) {
  if (n.has("value")) {
    Tensor value = *n.attributes.at("value").t;
    Tensor& out = output(g, n, 0, value.dtype, value.shape);
    out.data = value.data;
    out.kind = TensorKind::kConstant;
  } else if (n.has("value_float")) {
    set_constant<float>(g, n, 0, DType::kFloat, {}, {n.attr_f("value_float", 0)});
  } else if (n.has("value_floats")) {
    const auto& v = n.attributes.at("value_floats").floats;
    set_constant<float>(g, n, 0, DType::kFloat, {static_cast<int64_t>(v.size())}, v);
  } else if (n.has("value_int")) {
    set_constant<int64_t>(g, n, 0, DType::kInt64, {}, {n.attr_i("value_int", 0)});
  } else if (n.has("value_ints")) {
    const auto v = n.attr_ints("value_ints");
    set_constant<int64_t>(g, n, 0, DType::kInt64, {static_cast<int64_t>(v.size())}, v);
  } else {
    fail(n, "only value, value_float(s) and value_int(s) are supported");
  }
}

void lower_shape(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  const int64_t rank = static_cast<int64_t>(x.shape.size());
  auto clamp = [&](int64_t v) {
    return std::min(std::max(v < 0 ? v + rank : v, int64_t{0}), rank);
  };
  const int64_t start = clamp(n.attr_i("start", 0));
  const int64_t end = clamp(n.attr_i("end", rank));
  std::vector<int64_t> dims;
  for (int64_t i = start; i < end; ++i) dims.push_back(x.shape[static_cast<size_t>(i)]);
  set_constant<int64_t>(g, n, 0, DType::kInt64, {static_cast<int64_t>(dims.size())}, dims);
}

void lower_constant_of_shape(Graph& g, Node& n) {
  const Shape shape = constant_ints(g, n, 0, "shape");
  Tensor value;
  value.dtype = DType::kFloat;
  value.data.assign(4, 0);
  if (n.has("value")) value = *n.attributes.at("value").t;
  if (value.data.size() != dtype_size(value.dtype)) fail(n, "value must hold one element");
  const int64_t count = product(shape, 0, shape.size());
  Tensor& out = output(g, n, 0, value.dtype, shape);
  out.kind = TensorKind::kConstant;
  out.data.clear();
  for (int64_t i = 0; i < count; ++i)
    out.data.insert(out.data.end(), value.data.begin(), value.data.end());
}

void lower_range(Graph& g, Node& n) {
  const Tensor& start = input(g, n, 0);
  for (size_t i = 0; i < 3; ++i) {
    if (!input(g, n, i).is_constant()) fail(n, "start, limit and delta must be constant");
  }
  const DType t = start.dtype;
  const double s = start.reals().at(0);
  const double limit = input(g, n, 1).reals().at(0);
  const double delta = input(g, n, 2).reals().at(0);
  if (delta == 0) fail(n, "delta 0");
  const int64_t count = std::max<int64_t>(0, static_cast<int64_t>(std::ceil((limit - s) / delta)));
  dispatch(t, [&](auto v) {
    using T = decltype(v);
    std::vector<T> values;
    const T ts = static_cast<T>(s);
    const T td = static_cast<T>(delta);
    for (int64_t i = 0; i < count; ++i)
      values.push_back(static_cast<T>(ts + static_cast<T>(i) * td));
    if constexpr (std::is_same_v<T, bool>) {
      fail(n, "bool range");
    } else {
      set_constant<T>(g, n, 0, t, {count}, values);
    }
  });
}

using Lowering = void (*)(Graph&, Node&);

const std::map<std::string, Lowering>& lowerings() {
  static const std::map<std::string, Lowering> table = [] {
    std::map<std::string, Lowering> t;
    for (const auto& [name, op] : unary_ops()) t[name] = lower_unary;
    for (const auto& [name, op] : binary_ops()) t[name] = lower_binary;
    t["Where"] = lower_where;
    t["Cast"] = lower_cast;
    t["MatMul"] = lower_matmul;
    t["I2xMatMul"] = lower_matmul;
    t["Gemm"] = lower_gemm;
    t["Softmax"] = lower_softmax;
    t["LayerNormalization"] = lower_layer_norm;
    t["ReduceSum"] = lower_reduce;
    t["ReduceMean"] = lower_reduce;
    t["ReduceMax"] = lower_reduce;
    t["ArgMax"] = lower_argmax;
    t["TopK"] = lower_topk;
    t["Gather"] = lower_gather;
    t["GatherElements"] = lower_gather_elements;
    t["Transpose"] = lower_transpose;
    t["Slice"] = lower_slice;
    t["Expand"] = lower_expand;
    t["Tile"] = lower_tile;
    t["Concat"] = lower_concat;
    t["Reshape"] = lower_reshape;
    t["Flatten"] = lower_flatten;
    t["Squeeze"] = lower_squeeze;
    t["Unsqueeze"] = lower_unsqueeze;
    t["Identity"] = [](Graph& g, Node& n) { alias_output(g, n, input(g, n, 0).shape); };
    t["Constant"] = lower_constant;
    t["Shape"] = lower_shape;
    t["ConstantOfShape"] = lower_constant_of_shape;
    t["Range"] = lower_range;
    return t;
  }();
  return table;
}

}  // namespace

const std::vector<std::string>& supported_ops() {
  static const std::vector<std::string> ops = [] {
    std::vector<std::string> v;
    for (const auto& [name, fn] : lowerings()) {
      if (name.rfind("I2x", 0) != 0) v.push_back(name);
    }
    return v;
  }();
  return ops;
}

// Attributes each operator understands; any other fails generation rather
// than being silently ignored.
const std::set<std::string>& known_attributes(const std::string& op) {
  static const std::map<std::string, std::set<std::string>> table = {
      {"LeakyRelu", {"alpha"}},
      {"Clip", {"min", "max"}},
      {"Cast", {"to"}},
      {"I2xMatMul", {"activation", "activation_alpha"}},
      {"Gemm", {"alpha", "beta", "transA", "transB", "activation", "activation_alpha"}},
      {"Softmax", {"axis"}},
      {"LayerNormalization", {"axis", "epsilon", "stash_type"}},
      {"ReduceSum", {"axes", "keepdims", "noop_with_empty_axes"}},
      {"ReduceMean", {"axes", "keepdims", "noop_with_empty_axes"}},
      {"ReduceMax", {"axes", "keepdims", "noop_with_empty_axes"}},
      {"ArgMax", {"axis", "keepdims", "select_last_index"}},
      {"TopK", {"axis", "largest", "sorted", "k"}},
      {"Gather", {"axis"}},
      {"GatherElements", {"axis"}},
      {"Transpose", {"perm"}},
      {"Slice", {"starts", "ends", "axes"}},
      {"Concat", {"axis"}},
      {"Reshape", {"allowzero", "shape"}},
      {"Flatten", {"axis"}},
      {"Squeeze", {"axes"}},
      {"Unsqueeze", {"axes"}},
      {"Constant", {"value", "value_float", "value_floats", "value_int", "value_ints"}},
      {"Shape", {"start", "end"}},
      {"ConstantOfShape", {"value"}},
  };
  static const std::set<std::string> none;
  auto it = table.find(op);
  return it == table.end() ? none : it->second;
}

void lower_node(Graph& g, Node& n) {
  auto it = lowerings().find(n.op);
  if (it == lowerings().end()) fail(n, "operator is not supported");
  for (const auto& [name, value] : n.attributes) {
    if (known_attributes(n.op).count(name) == 0)
      fail(n, "attribute '" + name + "' is not supported");
  }
  for (int id : n.inputs) {
    if (id >= 0 && !g.at(id).shape_known)
      fail(n, "input '" + g.at(id).name + "' has no known shape");
  }
  n.call = KernelCall{};
  it->second(g, n);
}

}  // namespace i2x::codegen
