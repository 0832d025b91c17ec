// Views: the output is the input's bytes under another shape; no code is emitted.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "common.h"

namespace i2x::codegen::ops {
namespace {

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

void lower_identity(Graph& g, Node& n) { alias_output(g, n, input(g, n, 0).shape); }

}  // namespace

std::vector<OpRecord> view_ops() {
  return {
      {.name = "Reshape",
       .lowerings = float_path(lower_reshape),
       .attributes = {"allowzero", "shape"}},
      {.name = "Flatten", .lowerings = float_path(lower_flatten), .attributes = {"axis"}},
      {.name = "Squeeze", .lowerings = float_path(lower_squeeze), .attributes = {"axes"}},
      {.name = "Unsqueeze", .lowerings = float_path(lower_unsqueeze), .attributes = {"axes"}},
      {.name = "Identity", .lowerings = float_path(lower_identity)},
  };
}

}  // namespace i2x::codegen::ops
