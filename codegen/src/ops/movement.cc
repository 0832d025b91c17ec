// Data movement by strided copies: Transpose, Slice, Expand, Tile, Concat.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "common.h"
#include "i2x/kernels/copy.h"

namespace i2x::codegen::ops {
namespace {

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

}  // namespace

std::vector<OpRecord> movement_ops() {
  // The shape operands (Slice's bounds, Expand's shape, Tile's repeats) went
  // into the copy's walk at generation time: only the data is read.
  return {
      {.name = "Transpose",
       .lowerings = float_path(lower_transpose),
       .attributes = {"perm"},
       .headers = {"copy"},
       .runtime_inputs = reads_inputs({0})},
      {.name = "Slice",
       .lowerings = float_path(lower_slice),
       .attributes = {"starts", "ends", "axes"},  // opset < 10
       .headers = {"copy"},
       .runtime_inputs = reads_inputs({0})},
      {.name = "Expand",
       .lowerings = float_path(lower_expand),
       .headers = {"copy"},
       .runtime_inputs = reads_inputs({0})},
      {.name = "Tile",
       .lowerings = float_path(lower_tile),
       .headers = {"copy"},
       .runtime_inputs = reads_inputs({0})},
      {.name = "Concat",
       .lowerings = float_path(lower_concat),
       .attributes = {"axis"},
       .headers = {"copy"},
       .runtime_inputs = reads_all_inputs()},
  };
}

}  // namespace i2x::codegen::ops
