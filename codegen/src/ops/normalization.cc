// Normalisation over an axis: Softmax and LayerNormalization.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "common.h"
#include "i2x/kernels/layer_norm.h"
#include "i2x/kernels/softmax.h"

namespace i2x::codegen::ops {
namespace {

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

}  // namespace

std::vector<OpRecord> normalization_ops() {
  return {
      {.name = "Softmax",
       .lowerings = float_path(lower_softmax),
       .attributes = {"axis"},
       .headers = {"softmax"},
       .runtime_inputs = reads_inputs({0})},
      {.name = "LayerNormalization",
       .lowerings = float_path(lower_layer_norm),
       .attributes = {"axis", "epsilon", "stash_type"},
       .headers = {"layer_norm"},
       .runtime_inputs = reads_all_inputs()},
  };
}

}  // namespace i2x::codegen::ops
