// The fixed-point path's lowerings (NumericPath::kInt8 / kInt16): every op
// of a quantized graph calls a q_* reference kernel of runtime/kernels with
// its multipliers baked at generation time. quantize_graph() (quantize.cc)
// has set every tensor's storage type and scale (Tensor::quant) before the
// node is lowered; here the inputs are already integer. Data movement (views,
// Slice, Gather, GatherElements, Transpose, TopK, ReduceMax, Clip, Cast) is
// dtype-generic and keeps the float path's lowering (registry.cc adds it to both paths).
#include <fmt/format.h>

#include <cmath>
#include <map>
#include <set>

#include "common.h"
#include "i2x/kernels/matmul.h"
#include "i2x/kernels/q_elementwise.h"
#include "i2x/kernels/q_fixedpoint.h"
#include "i2x/kernels/q_gemm.h"
#include "i2x/kernels/q_gemm_packed.h"
#include "i2x/kernels/q_layer_norm.h"
#include "i2x/kernels/q_leaky_relu.h"
#include "i2x/kernels/q_sincos.h"
#include "i2x/kernels/q_softmax.h"

namespace i2x::codegen::ops {
namespace {

double qscale(const Node& n, const Tensor& t) {
  if (t.quant.scale.empty()) fail(n, "fixed point: tensor '" + t.name + "' has no scale");
  return static_cast<double>(t.quant.scale[0]);
}

DType storage(const Node& n, const Tensor& t) {
  if (t.quant.storage == DType::kUndefined)
    fail(n, "fixed point: tensor '" + t.name + "' has no storage type");
  return t.quant.storage;
}

bool is_q(DType t) {
  return t == DType::kInt8 || t == DType::kInt16 || t == DType::kUint8 || t == DType::kInt32;
}

void need_q(const Node& n, const Tensor& t) {
  if (!is_q(t.dtype))
    fail(n, fmt::format("fixed point: input '{}' is {}, not an integer code", t.name,
                        dtype_name(t.dtype)));
}

std::string qm(const k::QuantizedMultiplier& m) {
  return fmt::format("i2x::kernels::QuantizedMultiplier{{{}, {}}}", m.multiplier, m.shift);
}

std::string qm_array(const std::vector<k::QuantizedMultiplier>& v) {
  std::string s;
  for (const auto& m : v) s += fmt::format("{{{}, {}}}, ", m.multiplier, m.shift);
  return s;
}

int32_t round_saturate32(double v) {
  if (!(v == v)) return 0;
  if (v >= 2147483647.0) return 2147483647;
  if (v <= -2147483647.0) return -2147483647;
  return static_cast<int32_t>(std::llround(v));
}

std::vector<std::string> q_headers(std::initializer_list<const char*> names) {
  std::vector<std::string> v;
  for (const char* s : names) v.emplace_back(s);
  return v;
}

// Integer lowering calls are emitted only: a quantized graph folds nothing.
void no_host(Node& n) {
  const std::string name = n.name;
  n.call.host = [name](const Ins&, const Outs&) {
    throw GenerationError("node '" + name + "': fixed-point kernels do not run at generation time");
  };
}

// MatMul / Gemm / I2xMatMul with a constant int8 weight [K, N] (quantize_graph
// converted it, per output channel) into q_gemm_simd with bias,
// requantization and ReLU / LeakyReLU in the epilogue. The weight is packed
// here, at generation time, into the 16c4 layout every SIMD variant reads
// (q_gemm_packed.h): a new constant replaces B as the node's input, so the
// unpacked one is no longer emitted. The build's ISA flags pick the variant.
void lower_q_matmul(Graph& g, Node& n) {
  const Tensor& a = input(g, n, 0);
  const Tensor& w = input(g, n, 1);
  need_q(n, a);
  if (!w.is_constant() || w.dtype != DType::kInt8 || w.shape.size() != 2)
    fail(n, "fixed point: B must be a constant int8 [K, N] weight");
  if (a.dtype != DType::kInt8 && a.dtype != DType::kInt16)
    fail(n, "fixed point: A must be int8/int16");
  if (n.attr_i("transA", 0) != 0 || n.attr_i("transB", 0) != 0)
    fail(n, "fixed point: transposes are resolved by quantize_graph");
  if (n.attr_f("alpha", 1.0f) != 1.0f || n.attr_f("beta", 1.0f) != 1.0f)
    fail(n, "fixed point: Gemm alpha / beta other than 1");
  const int64_t kk = w.shape[0];
  const int64_t cols = w.shape[1];
  if (a.shape.empty() || a.shape.back() != kk) fail(n, "fixed point: inner dimensions differ");
  if (kk > (a.dtype == DType::kInt16 ? k::kQGemmMaxK<int16_t> : k::kQGemmMaxK<int8_t>))
    fail(n, "fixed point: K beyond the exact int32 sum");
  const int64_t rows = a.elements() / kk;
  Shape out_shape = a.shape;
  out_shape.back() = cols;
  const Tensor& o = g.at(n.outputs[0]);
  const DType tc = storage(n, o);
  const double sa = qscale(n, a);
  const double sy = qscale(n, o);
  std::vector<k::QuantizedMultiplier> requant;
  for (int64_t j = 0; j < cols; ++j)
    requant.push_back(k::quantize_multiplier(sa * static_cast<double>(w.quant.scale.at(j)) / sy));
  std::string bias_literal;
  const bool has_bias = has_input(n, 2);
  if (has_bias) {
    const Tensor& b = input(g, n, 2);
    if (!b.is_constant() || b.elements() != cols)
      fail(n, "fixed point: the bias must be a constant of N values");
    const std::vector<double> bv = b.reals();
    for (int64_t j = 0; j < cols; ++j) {
      bias_literal += fmt::format(
          "{}, ", round_saturate32(bv[j] / (sa * static_cast<double>(w.quant.scale.at(j)))));
    }
  }
  const auto act = static_cast<k::Activation>(n.attr_i("activation", 0));
  if (act != k::Activation::kNone && act != k::Activation::kRelu &&
      act != k::Activation::kLeakyRelu)
    fail(n, "fixed point: only ReLU / LeakyReLU epilogues");
  const char* act_name = act == k::Activation::kRelu        ? "kRelu"
                         : act == k::Activation::kLeakyRelu ? "kLeakyRelu"
                                                            : "kNone";
  const k::QuantizedMultiplier alpha =
      k::quantize_multiplier(static_cast<double>(n.attr_f("activation_alpha", 0.01f)));
  output(g, n, 0, tc, out_shape);
  const DType ta = a.dtype;
  if (const int done = g.find(w.name + "/packed16c4");
      done >= 0 && g.at(done).is_constant() && g.at(done).quant.scale == w.quant.scale &&
      g.at(done).shape == Shape{k::q_gemm_packed_size(kk, cols)}) {
    n.inputs[1] = done;  // a weight two MatMuls share is packed (and emitted) once
  } else {
    Tensor packed;
    packed.name = w.name + "/packed16c4";
    packed.dtype = DType::kInt8;
    packed.kind = TensorKind::kConstant;
    packed.shape = {k::q_gemm_packed_size(kk, cols)};
    packed.shape_known = true;
    packed.quant = w.quant;
    packed.data.resize(static_cast<size_t>(packed.shape[0]));
    k::q_gemm_pack_b(kk, cols, w.as<int8_t>(), cols, reinterpret_cast<int8_t*>(packed.data.data()));
    n.inputs[1] = g.add_tensor(std::move(packed));  // w is not used after this
  }
  n.call.headers = q_headers({"q_gemm_simd"});
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format(
        "{{\n  static constexpr i2x::kernels::QuantizedMultiplier kRequant[] = {{{}}};\n{}"
        "  i2x::kernels::q_gemm_simd<{}, {}>({}, {}, {}, {}, {}, {}, {}, {}, "
        "i2x::kernels::QGemmEpilogue{{{}, 0, 1, kRequant, 1, i2x::kernels::Activation::{}, "
        "{}}});\n}}",
        qm_array(requant),
        has_bias ? fmt::format("  static constexpr std::int32_t kBias[] = {{{}}};\n", bias_literal)
                 : "",
        t1(ta), t1(tc), rows, cols, kk, in[0], kk, in[1], out[0], cols,
        has_bias ? "kBias" : "nullptr", act_name, qm(alpha));
  };
  no_host(n);
}

// A Relu / LeakyRelu taken into a LayerNorm's epilogue (fuse_q_layer_norm_
// activations): the LayerNorm's own output storage and scale (the fused
// call saturates to it first, as the two ops did) and the activation's
// multipliers from that scale to the activation's output.
struct FusedActivation {
  DType mid = DType::kUndefined;
  double mid_scale = 0.0;
  k::QLeakyRelu p;
};

void lower_q_layer_norm_impl(Graph& g, Node& n, const FusedActivation* act) {
  const Tensor& x = input(g, n, 0);
  need_q(n, x);
  const int64_t axis =
      normalize_axis(n, n.attr_i("axis", -1), static_cast<int64_t>(x.shape.size()));
  if (axis != static_cast<int64_t>(x.shape.size()) - 1) fail(n, "fixed point: the last axis only");
  const int64_t inner = x.shape.back();
  if (inner > k::kQLayerNormMaxInner) fail(n, "fixed point: row too long");
  const int64_t outer = x.elements() / inner;
  const Tensor& gamma = input(g, n, 1);
  if (!gamma.is_constant()) fail(n, "fixed point: gamma must be constant");
  const Tensor& o = g.at(n.outputs[0]);
  const DType ty = storage(n, o);
  const double sx = qscale(n, x);
  // The LayerNorm's own output scale: the activation's input where one is fused.
  const double sy = act != nullptr ? act->mid_scale : qscale(n, o);
  const std::vector<double> gv = gamma.reals();
  std::vector<double> bv(static_cast<size_t>(inner), 0.0);
  if (has_input(n, 2)) bv = input(g, n, 2).reals();
  std::vector<k::QuantizedMultiplier> gm;
  std::string beta;
  for (int64_t i = 0; i < inner; ++i) {
    gm.push_back(k::q_layer_norm_gamma(gv.at(i % gv.size()), sy));
    beta += fmt::format("{}, ", k::q_layer_norm_beta(bv.at(i % bv.size()), sy));
  }
  const int64_t eps = k::q_layer_norm_epsilon(static_cast<double>(n.attr_f("epsilon", 1e-5f)), sx);
  output(g, n, 0, ty, x.shape);
  const DType tx = x.dtype;
  n.call.headers = q_headers({"q_layer_norm_vec"});  // the reference's bits, SIMD
  const std::string params = fmt::format(
      "{{\n  static constexpr i2x::kernels::QuantizedMultiplier kGamma[] = {{{}}};\n"
      "  static constexpr std::int32_t kBeta[] = {{{}}};\n",
      qm_array(gm), beta);
  if (act == nullptr) {
    n.call.emit = [=](const Strings& in, const Strings& out) {
      return params + fmt::format(
                          "  i2x::kernels::q_layer_norm_vec<{}, {}>({}, {}, {}, "
                          "i2x::kernels::QLayerNorm{{{}, kGamma, kBeta}}, {});\n}}",
                          t1(tx), t1(ty), outer, inner, in[0], eps, out[0]);
    };
  } else {
    const DType tm = act->mid;
    const k::QLeakyRelu p = act->p;
    n.call.emit = [=](const Strings& in, const Strings& out) {
      return params + fmt::format(
                          "  i2x::kernels::q_layer_norm_leaky_relu_vec<{}, {}, {}>({}, {}, {}, "
                          "i2x::kernels::QLayerNorm{{{}, kGamma, kBeta}}, "
                          "i2x::kernels::QLeakyRelu{{{}, {}}}, {});\n}}",
                          t1(tx), t1(tm), t1(ty), outer, inner, in[0], eps, qm(p.positive),
                          qm(p.negative), out[0]);
    };
  }
  no_host(n);
}

void lower_q_layer_norm(Graph& g, Node& n) { lower_q_layer_norm_impl(g, n, nullptr); }

// Relu (alpha 0) and LeakyRelu: q_leaky_relu (its SIMD variant
// q_leaky_relu_vec, the same bits), input and output scales may differ.
void lower_q_leaky_relu(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  need_q(n, x);
  const Tensor& o = g.at(n.outputs[0]);
  const DType ty = storage(n, o);
  const double alpha = n.op == "LeakyRelu" ? static_cast<double>(n.attr_f("alpha", 0.01f)) : 0.0;
  const k::QLeakyRelu p = k::q_leaky_relu_params(qscale(n, x), qscale(n, o), alpha);
  output(g, n, 0, ty, x.shape);
  const DType tx = x.dtype;
  const int64_t count = x.elements();
  n.call.in_place_ok = tx == ty;
  n.call.headers = q_headers({"q_elementwise_vec"});
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format(
        "i2x::kernels::q_leaky_relu_vec<{}, {}>({}, {}, i2x::kernels::QLeakyRelu{{{}, {}}}, {});",
        t1(tx), t1(ty), count, in[0], qm(p.positive), qm(p.negative), out[0]);
  };
  no_host(n);
}

// Add / Sub (q_add), Mul (q_mul, also the 0/1 mask select: a uint8 mask at
// scale 1), each by its SIMD variant (q_elementwise_vec.h, the same bits),
// Div of an int32 sum by an int32 count (q_divide_rounded).
void lower_q_binary(Graph& g, Node& n) {
  if (n.inputs.size() != 2) fail(n, "wrong number of inputs");
  const Tensor& a = input(g, n, 0);
  const Tensor& b = input(g, n, 1);
  need_q(n, a);
  need_q(n, b);
  const Shape out_shape = broadcast(n, {a.shape, b.shape});
  const Tensor& o = g.at(n.outputs[0]);
  const DType ty = storage(n, o);
  const double sa = qscale(n, a);
  const double sb = qscale(n, b);
  const double sy = qscale(n, o);
  const k::BroadcastShape walk =
      make_walk(n, out_shape,
                {broadcast_strides(a.shape, out_shape), broadcast_strides(b.shape, out_shape),
                 contiguous_strides(out_shape)});
  output(g, n, 0, ty, out_shape);
  const DType ta = a.dtype;
  const DType tb = b.dtype;
  n.call.in_place_ok = a.shape == out_shape && ta == ty;
  n.call.headers = q_headers({"q_elementwise_vec"});
  const std::string w = walk_literal(walk);
  if (n.op == "Add" || n.op == "Sub") {
    if (ta == DType::kInt32 || tb == DType::kInt32) fail(n, "fixed point: Add of int32");
    const k::QAdd p = (ta == DType::kInt16 || tb == DType::kInt16)
                          ? k::q_add_params<int16_t, int16_t>(sa, sb, sy, n.op == "Sub")
                          : k::q_add_params<int8_t, int8_t>(sa, sb, sy, n.op == "Sub");
    n.call.emit = [=](const Strings& in, const Strings& out) {
      return fmt::format(
          "i2x::kernels::q_add_vec<{}, {}, {}>({}, {}, {}, i2x::kernels::QAdd{{{}, {}, {}, {}}}, "
          "{});",
          t1(ta), t1(tb), t1(ty), w, in[0], in[1], p.left_shift, qm(p.a), qm(p.b), qm(p.out),
          out[0]);
    };
  } else if (n.op == "Mul") {
    if (ta == DType::kInt32 || tb == DType::kInt32) fail(n, "fixed point: Mul of int32");
    const k::QMul p = k::q_mul_params(sa, sb, sy);
    n.call.emit = [=](const Strings& in, const Strings& out) {
      return fmt::format(
          "i2x::kernels::q_mul_vec<{}, {}, {}>({}, {}, {}, i2x::kernels::QMul{{{}}}, {});", t1(ta),
          t1(tb), t1(ty), w, in[0], in[1], qm(p.out), out[0]);
    };
  } else if (n.op == "Div") {
    if (ta != DType::kInt32 || tb != DType::kInt32)
      fail(n, "fixed point: Div only of an int32 sum by an int32 count");
    const k::QuantizedMultiplier m = k::quantize_multiplier(sa / (sb * sy));
    n.call.emit = [=](const Strings& in, const Strings& out) {
      return fmt::format("i2x::kernels::q_divide_rounded<{}>({}, {}, {}, {}, {});", t1(ty), w,
                         in[0], in[1], qm(m), out[0]);
    };
  } else {
    fail(n, "fixed point: no integer lowering");
  }
  no_host(n);
}

// Softmax over the last axis, unmasked: int16 at 1 / 32767.
void lower_q_softmax(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  need_q(n, x);
  const int64_t rank = static_cast<int64_t>(x.shape.size());
  if (normalize_axis(n, n.attr_i("axis", -1), rank) != rank - 1)
    fail(n, "fixed point: last axis only");
  const int64_t axis = x.shape.back();
  if (axis > k::kQSoftmaxMaxAxis) fail(n, "fixed point: axis too long");
  const k::QSoftmax p = k::q_softmax_params(qscale(n, x));
  output(g, n, 0, DType::kInt16, x.shape);
  const DType tx = x.dtype;
  const int64_t outer = x.elements() / axis;
  n.call.headers = q_headers({"q_softmax"});
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format(
        "i2x::kernels::q_softmax<{}>({}, {}, {}, nullptr, 0, i2x::kernels::QSoftmax{{{}}}, {});",
        t1(tx), outer, axis, in[0], qm(p.to_arg), out[0]);
  };
  no_host(n);
}

// Sin by the quarter-wave table: int16 at 1 / 32767.
void lower_q_sin(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  need_q(n, x);
  const k::QPhase p = k::q_phase_params(qscale(n, x));
  if (p.multiplier == 0) fail(n, "fixed point: input scale beyond the phase map");
  output(g, n, 0, DType::kInt16, x.shape);
  const DType tx = x.dtype;
  const int64_t count = x.elements();
  n.call.headers = q_headers({"q_sincos"});
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format(
        "{{\n  static constexpr i2x::kernels::QPhase kPhase[] = {{{{{}, {}}}}};\n"
        "  i2x::kernels::q_sincos<{}>(1, {}, {}, kPhase, 0, false, {});\n}}",
        p.multiplier, p.shift, t1(tx), count, in[0], out[0]);
  };
  no_host(n);
}

// Concat: every operand rescaled to the output's scale (q_concat_part by its
// SIMD variant q_concat_part_vec, the same bits).
void lower_q_concat(Graph& g, Node& n) {
  const Tensor& first = input(g, n, 0);
  const int64_t rank = static_cast<int64_t>(first.shape.size());
  const int64_t axis = normalize_axis(n, n.attr_i("axis", 0), rank);
  Shape out_shape = first.shape;
  out_shape[static_cast<size_t>(axis)] = 0;
  for (size_t i = 0; i < n.inputs.size(); ++i) {
    need_q(n, input(g, n, i));
    out_shape[static_cast<size_t>(axis)] += input(g, n, i).shape[static_cast<size_t>(axis)];
  }
  const Tensor& o = g.at(n.outputs[0]);
  const DType ty = storage(n, o);
  const double sy = qscale(n, o);
  const int64_t outer = product(out_shape, 0, static_cast<size_t>(axis));
  const int64_t row = product(out_shape, static_cast<size_t>(axis), out_shape.size());
  struct Part {
    DType t;
    int64_t part, column;
    k::QuantizedMultiplier m;
  };
  std::vector<Part> parts;
  int64_t column = 0;
  for (size_t i = 0; i < n.inputs.size(); ++i) {
    const Tensor& x = input(g, n, i);
    const int64_t part = product(x.shape, static_cast<size_t>(axis), x.shape.size());
    parts.push_back({x.dtype, part, column, k::quantize_multiplier(qscale(n, x) / sy)});
    column += part;
  }
  output(g, n, 0, ty, out_shape);
  n.call.headers = q_headers({"q_elementwise_vec"});  // q_concat_part's bits, SIMD
  n.call.emit = [=](const Strings& in, const Strings& out) {
    std::string s;
    for (size_t i = 0; i < parts.size(); ++i) {
      s += fmt::format("i2x::kernels::q_concat_part_vec<{}, {}>({}, {}, {}, {}, {}, {}, {});\n",
                       t1(parts[i].t), t1(ty), outer, parts[i].part, row, parts[i].column, in[i],
                       qm(parts[i].m), out[0]);
    }
    return s;
  };
  no_host(n);
}

// The boundary: float -> int8 / int16 (q_quantize), float mask -> uint8
// 0/1 (q_mask_from_float), int -> float (q_dequantize). The quantize and
// mask steps count saturated inputs.
void lower_q_quantize(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  if (x.dtype != DType::kFloat) fail(n, "quantizes float only");
  const Tensor& o = g.at(n.outputs[0]);
  const DType ty = storage(n, o);
  output(g, n, 0, ty, x.shape);
  const int64_t count = x.elements();
  n.call.headers = q_headers({"q_requantize"});
  n.call.counts_saturations = true;
  if (ty == DType::kUint8) {
    n.call.emit = [=](const Strings& in, const Strings& out) {
      return fmt::format("i2x::kernels::q_mask_from_float({}, {}, {})", count, in[0], out[0]);
    };
  } else {
    // inv_scale rounded once to float here; at run time one IEEE product and
    // nearbyint (ties to even): the same bits on every IEEE-754 target (the
    // vec variant: the same product and rounding on lanes where the ISA has them).
    const float inv = static_cast<float>(1.0 / qscale(n, o));
    n.call.headers = q_headers({"q_requantize", "q_elementwise_vec"});
    n.call.emit = [=](const Strings& in, const Strings& out) {
      return fmt::format("i2x::kernels::q_quantize_vec<{}>({}, {}, {}, {})", t1(ty), count, in[0],
                         value_literal(DType::kFloat, static_cast<double>(inv)), out[0]);
    };
  }
  no_host(n);
}

void lower_q_dequantize(Graph& g, Node& n) {
  const Tensor& x = input(g, n, 0);
  need_q(n, x);
  output(g, n, 0, DType::kFloat, x.shape);
  const int64_t count = x.elements();
  const float scale = static_cast<float>(qscale(n, x));
  const DType tx = x.dtype;
  n.call.headers = q_headers({"q_requantize"});
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::q_dequantize<{}>({}, {}, {}, {});", t1(tx), count, in[0],
                       value_literal(DType::kFloat, static_cast<double>(scale)), out[0]);
  };
  no_host(n);
}

}  // namespace

// See ops.h. The LayerNorm's output tensor stays in the graph, read and
// written by no node (its scale is in the fused call's multipliers).
int fuse_q_layer_norm_activations(Graph& g) {
  std::map<int, std::vector<size_t>> readers;
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    for (int id : g.nodes[i].inputs) {
      if (id >= 0) readers[id].push_back(i);
    }
  }
  const std::set<int> outputs(g.outputs.begin(), g.outputs.end());
  std::vector<bool> removed(g.nodes.size(), false);
  int fused = 0;
  for (Node& ln : g.nodes) {
    if (ln.op != "LayerNormalization" || ln.outputs.size() != 1 || ln.outputs[0] < 0) continue;
    const int mid = ln.outputs[0];
    const Tensor& t = g.at(mid);
    if ((t.dtype != DType::kInt8 && t.dtype != DType::kInt16) || outputs.count(mid) != 0) continue;
    const auto it = readers.find(mid);
    if (it == readers.end() || it->second.size() != 1) continue;
    Node& act = g.nodes[it->second[0]];
    if ((act.op != "Relu" && act.op != "LeakyRelu") || act.in_init != ln.in_init ||
        act.inputs.size() != 1 || act.outputs.size() != 1 || act.outputs[0] < 0)
      continue;
    const Tensor& y = g.at(act.outputs[0]);
    if (y.dtype != DType::kInt8 && y.dtype != DType::kInt16) continue;
    const double alpha =
        act.op == "LeakyRelu" ? static_cast<double>(act.attr_f("alpha", 0.01f)) : 0.0;
    FusedActivation f;
    f.mid = t.dtype;
    f.mid_scale = qscale(ln, t);
    f.p = k::q_leaky_relu_params(qscale(act, t), qscale(act, y), alpha);
    ln.outputs[0] = act.outputs[0];
    ln.call = KernelCall{};
    lower_q_layer_norm_impl(g, ln, &f);
    removed[it->second[0]] = true;
    ++fused;
  }
  std::vector<Node> kept;
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    if (!removed[i]) kept.push_back(std::move(g.nodes[i]));
  }
  g.nodes = std::move(kept);
  return fused;
}

const std::map<std::string, Lowering>& fixed_point_lowerings() {
  static const std::map<std::string, Lowering> m = {
      {"MatMul", lower_q_matmul},
      {"Gemm", lower_q_matmul},
      {"I2xMatMul", lower_q_matmul},
      {"LayerNormalization", lower_q_layer_norm},
      {"Relu", lower_q_leaky_relu},
      {"LeakyRelu", lower_q_leaky_relu},
      {"Add", lower_q_binary},
      {"Sub", lower_q_binary},
      {"Mul", lower_q_binary},
      {"Div", lower_q_binary},
      {"Softmax", lower_q_softmax},
      {"Sin", lower_q_sin},
      {"Concat", lower_q_concat},
      {"I2xQuantize", lower_q_quantize},
      {"I2xDequantize", lower_q_dequantize},
  };
  return m;
}

const std::set<std::string>& dtype_generic_ops() {
  static const std::set<std::string> s = {"Reshape",  "Flatten",   "Squeeze",       "Unsqueeze",
                                          "Identity", "Transpose", "Slice",         "Gather",
                                          "TopK",     "ReduceMax", "ReduceSum",     "Clip",
                                          "Cast",     "Expand",    "GatherElements"};
  return s;
}

std::vector<OpRecord> quantized_ops() {
  return {
      {.name = "I2xQuantize",  // the fixed-point path's input boundary (quantize.cc)
       .lowerings = {{NumericPath::kInt8, lower_q_quantize},
                     {NumericPath::kInt16, lower_q_quantize}},
       .headers = {},
       .runtime_inputs = reads_all_inputs(),
       .listing = OpListing::kInternal},
      {.name = "I2xDequantize",  // and its output boundary
       .lowerings = {{NumericPath::kInt8, lower_q_dequantize},
                     {NumericPath::kInt16, lower_q_dequantize}},
       .headers = {},
       .runtime_inputs = reads_all_inputs(),
       .listing = OpListing::kInternal},
  };
}

}  // namespace i2x::codegen::ops
