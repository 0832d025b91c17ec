// Matrix products: MatMul, Gemm and the fused I2xMatMul (MatMul + bias + activation).
#include "i2x/kernels/matmul.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "common.h"

namespace i2x::codegen::ops {
namespace {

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

}  // namespace

std::vector<OpRecord> matmul_ops() {
  return {
      {.name = "MatMul",
       .lowerings = float_path(lower_matmul),
       .headers = {"matmul"},
       .runtime_inputs = reads_inputs({0, 1})},
      {.name = "Gemm",
       .lowerings = float_path(lower_gemm),
       // activation*: set by the fusion pass (passes.cc)
       .attributes = {"alpha", "beta", "transA", "transB", "activation", "activation_alpha"},
       .headers = {"matmul"},
       .runtime_inputs = reads_all_inputs()},
      {.name = "I2xMatMul",  // made by fuse_matmul_bias_activation
       .lowerings = float_path(lower_matmul),
       .attributes = {"activation", "activation_alpha"},
       .headers = {"matmul"},
       .runtime_inputs = reads_all_inputs(),
       .listing = OpListing::kInternal},
  };
}

}  // namespace i2x::codegen::ops
