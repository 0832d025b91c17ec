// Shape computations, always evaluated at generation time: Constant, Shape, ConstantOfShape, Range.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "common.h"

namespace i2x::codegen::ops {
namespace {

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

}  // namespace

std::vector<OpRecord> shape_ops() {
  return {
      {.name = "Constant",
       .lowerings = float_path(lower_constant),
       .attributes = {"value", "value_float", "value_floats", "value_int", "value_ints"},
       .listing = OpListing::kFoldOnly},
      {.name = "Shape",
       .lowerings = float_path(lower_shape),
       .attributes = {"start", "end"},
       .listing = OpListing::kFoldOnly},
      {.name = "ConstantOfShape",
       .lowerings = float_path(lower_constant_of_shape),
       .attributes = {"value"},
       .listing = OpListing::kFoldOnly},
      {.name = "Range", .lowerings = float_path(lower_range), .listing = OpListing::kFoldOnly},
  };
}

}  // namespace i2x::codegen::ops
