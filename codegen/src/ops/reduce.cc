// Reductions over axes: ReduceSum / ReduceMean / ReduceMax, ArgMax, TopK.
#include "i2x/kernels/reduce.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "common.h"
#include "i2x/kernels/topk.h"

namespace i2x::codegen::ops {
namespace {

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

}  // namespace

std::vector<OpRecord> reduce_ops() {
  std::vector<OpRecord> records;
  for (const char* name : {"ReduceSum", "ReduceMean", "ReduceMax"}) {
    records.push_back({.name = name,
                       .lowerings = float_path(lower_reduce),
                       .attributes = {"axes", "keepdims", "noop_with_empty_axes"},
                       .headers = {"reduce"},
                       .runtime_inputs = reads_inputs({0})});  // axes: generation time
  }
  records.push_back({.name = "ArgMax",
                     .lowerings = float_path(lower_argmax),
                     .attributes = {"axis", "keepdims", "select_last_index"},
                     .headers = {"reduce"},
                     .runtime_inputs = reads_inputs({0})});
  records.push_back({.name = "TopK",
                     .lowerings = float_path(lower_topk),
                     .attributes = {"axis", "largest", "sorted", "k"},
                     .headers = {"topk"},
                     .runtime_inputs = reads_inputs({0})});  // K: generation time
  return records;
}

}  // namespace i2x::codegen::ops
