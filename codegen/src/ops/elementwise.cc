// Elementwise operators: unary math, binary arithmetic and comparisons, Where, Cast.
#include "i2x/kernels/elementwise.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "common.h"
#include "i2x/kernels/binary.h"

namespace i2x::codegen::ops {
namespace {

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

}  // namespace

std::vector<OpRecord> elementwise_ops() {
  std::vector<OpRecord> records;
  for (const auto& [name, op] : unary_ops()) {
    std::set<std::string> attributes;
    if (name == "LeakyRelu") attributes = {"alpha"};
    if (name == "Clip") attributes = {"min", "max"};  // opset < 11; later, inputs 1 and 2
    records.push_back({.name = name,
                       .lowerings = float_path(lower_unary),
                       .attributes = attributes,
                       .headers = {"elementwise"},
                       .runtime_inputs = reads_inputs({0})});
  }
  for (const auto& [name, op] : binary_ops()) {
    records.push_back({.name = name,
                       .lowerings = float_path(lower_binary),
                       // Min or Max of one input is a copy through unary().
                       .headers = {"binary", "elementwise"},
                       .runtime_inputs = reads_all_inputs()});
  }
  records.push_back({.name = "Where",
                     .lowerings = float_path(lower_where),
                     .headers = {"binary"},
                     .runtime_inputs = reads_all_inputs()});
  records.push_back({.name = "Cast",
                     .lowerings = float_path(lower_cast),
                     .attributes = {"to"},
                     .headers = {"elementwise"},
                     .runtime_inputs = reads_inputs({0})});
  return records;
}

}  // namespace i2x::codegen::ops
