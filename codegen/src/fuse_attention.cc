// GATv2 attention fusion. Starting from each Softmax, matches the exporter's
// pattern exactly
//   z = LeakyRelu(Add(q, keys)); s = MatMul(z, W) [+ bias]; a = Softmax(s, axis=-2)
//   out = ReduceSum(Mul(Unsqueeze(a, -1), Reshape(values, [..., H, D/H])), axis=-3)
// where keys and values are one tensor or the sum of two, each a plain tensor
// or a view of one through Gather(axis 0), Transpose, Unsqueeze, Squeeze and
// Reshape (unit dims only), and replaces the ReduceSum's producer chain by one
// I2xGatv2 call that reads those base tensors directly. Anything else is left
// to the unfused ops, with the reason in the generator's report.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>

#include "i2x/codegen/ops.h"
#include "i2x/codegen/passes.h"
#include "i2x/codegen/quantize.h"
#include "i2x/kernels/gatv2.h"
#include "i2x/kernels/q_fixedpoint.h"

namespace i2x::codegen {
namespace {

using Shape = std::vector<int64_t>;

struct NotMatched {
  std::string why;
};

Shape contiguous(const Shape& s) {
  Shape st(s.size(), 1);
  for (size_t i = s.size(); i-- > 1;) st[i - 1] = st[i] * s[i];
  return st;
}

// A tensor seen as rows of a base tensor: per dim of `shape`, the stride in
// the base and in the gather index.
struct RowView {
  int base = -1;
  int index = -1;
  int64_t index_extent = 0;
  int64_t index_step = 0;
  Shape shape;
  Shape stride;
  Shape index_stride;
};

// The same rows in the attention space [B, Q, E, D] (right-aligned broadcast).
struct SpaceView {
  RowView view;
  int64_t stride[4] = {0, 0, 0, 0};
  int64_t index_stride[4] = {0, 0, 0, 0};
};

class Matcher {
 public:
  explicit Matcher(const Graph& g)
      : g_(g), producer_(g.tensors.size(), -1), uses_(g.tensors.size(), 0) {
    for (size_t i = 0; i < g.nodes.size(); ++i) {
      for (int id : g.nodes[i].outputs) {
        if (id >= 0) producer_[static_cast<size_t>(id)] = static_cast<int>(i);
      }
      for (int id : g.nodes[i].inputs) {
        if (id >= 0) ++uses_[static_cast<size_t>(id)];
      }
    }
    for (int id : g.outputs) uses_[static_cast<size_t>(id)] += 1000;
  }

  const Node* producer(int id) const {
    const int p = producer_[static_cast<size_t>(id)];
    return p < 0 ? nullptr : &g_.nodes[static_cast<size_t>(p)];
  }
  int uses(int id) const { return uses_[static_cast<size_t>(id)]; }

  // The one node reading `id`, or null.
  const Node* sole_consumer(int id) const {
    if (uses(id) != 1) return nullptr;
    for (const Node& n : g_.nodes) {
      if (std::find(n.inputs.begin(), n.inputs.end(), id) != n.inputs.end()) return &n;
    }
    return nullptr;
  }

  RowView plain(int id) const {
    RowView v;
    v.base = id;
    v.shape = g_.at(id).shape;
    v.stride = contiguous(v.shape);
    v.index_stride.assign(v.shape.size(), 0);
    return v;
  }

  // Follows Gather / Transpose / unit-dim views back to a materialised tensor.
  RowView trace(int id, int depth = 0) const {
    const Node* p = producer(id);
    if (p == nullptr || depth > 8) return plain(id);
    const Tensor& t = g_.at(id);
    if (p->op == "Gather" && p->attr_i("axis", 0) == 0 && p->inputs.size() == 2) {
      const Tensor& data = g_.at(p->inputs[0]);
      const Tensor& idx = g_.at(p->inputs[1]);
      if (idx.dtype != DType::kInt64 || data.dtype != DType::kFloat || data.shape.empty() ||
          idx.is_constant()) {
        return plain(id);
      }
      RowView v;
      v.base = p->inputs[0];
      v.index = p->inputs[1];
      const Shape ds = contiguous(data.shape);
      v.index_extent = data.shape[0];
      v.index_step = ds[0];
      const Shape is = contiguous(idx.shape);
      for (size_t i = 0; i < idx.shape.size(); ++i) {
        v.shape.push_back(idx.shape[i]);
        v.stride.push_back(0);
        v.index_stride.push_back(is[i]);
      }
      for (size_t i = 1; i < data.shape.size(); ++i) {
        v.shape.push_back(data.shape[i]);
        v.stride.push_back(ds[i]);
        v.index_stride.push_back(0);
      }
      return v;
    }
    if (p->op == "Transpose") {
      const RowView in = trace(p->inputs[0], depth + 1);
      std::vector<int64_t> perm = p->attr_ints("perm");
      if (perm.empty()) {
        for (size_t i = in.shape.size(); i-- > 0;) perm.push_back(static_cast<int64_t>(i));
      }
      if (perm.size() != in.shape.size()) return plain(id);
      RowView v = in;
      for (size_t i = 0; i < perm.size(); ++i) {
        const size_t from = static_cast<size_t>(perm[i]);
        v.shape[i] = in.shape[from];
        v.stride[i] = in.stride[from];
        v.index_stride[i] = in.index_stride[from];
      }
      return v;
    }
    if (p->call.alias) {  // Reshape, Unsqueeze, Squeeze, Identity, Flatten
      const RowView in = trace(p->inputs[0], depth + 1);
      if (in.base == p->inputs[0] && in.index < 0) return plain(id);  // contiguous already
      // Only unit dims may come or go: the non-unit dims must be the same sequence.
      RowView v = in;
      v.shape = t.shape;
      v.stride.clear();
      v.index_stride.clear();
      size_t j = 0;
      for (int64_t d : t.shape) {
        if (d == 1) {
          v.stride.push_back(0);
          v.index_stride.push_back(0);
          continue;
        }
        while (j < in.shape.size() && in.shape[j] == 1) ++j;
        if (j >= in.shape.size() || in.shape[j] != d) return plain(id);
        v.stride.push_back(in.stride[j]);
        v.index_stride.push_back(in.index_stride[j]);
        ++j;
      }
      while (j < in.shape.size() && in.shape[j] == 1) ++j;
      if (j != in.shape.size()) return plain(id);
      return v;
    }
    return plain(id);
  }

  // Right-aligns `v` with the space; last dim must be D contiguous (or, for
  // the bias, any broadcast).
  static std::optional<SpaceView> in_space(const RowView& v, const Shape& space, bool rows) {
    if (v.shape.size() > space.size()) return std::nullopt;
    SpaceView s;
    s.view = v;
    const size_t lead = 4 - space.size();
    for (size_t i = 0; i < v.shape.size(); ++i) {
      const size_t si = space.size() - v.shape.size() + i;
      if (v.shape[i] != 1 && v.shape[i] != space[si]) return std::nullopt;
      if (v.shape[i] == 1) continue;
      s.stride[lead + si] = v.stride[i];
      s.index_stride[lead + si] = v.index_stride[i];
    }
    if (rows && (v.shape.empty() || v.shape.back() != space.back() || s.stride[3] != 1 ||
                 s.index_stride[3] != 0)) {
      return std::nullopt;
    }
    return s;
  }

  // One or two row sources summed by the producer of `id`.
  std::vector<SpaceView> sources(int id, const Shape& space, const char* what) const {
    std::vector<int> terms = {id};
    const Node* p = producer(id);
    if (p != nullptr && p->op == "Add" && p->inputs.size() == 2 &&
        g_.at(p->inputs[0]).dtype == DType::kFloat) {
      terms = {p->inputs[0], p->inputs[1]};
    }
    std::vector<SpaceView> out;
    for (int t : terms) {
      auto s = in_space(trace(t), space, true);
      if (!s) {
        if (terms.size() == 2) return sources_single(id, space, what);
        throw NotMatched{
            fmt::format("{} '{}' does not map onto [B, Q, E, D] rows", what, g_.at(t).name)};
      }
      out.push_back(*s);
    }
    return out;
  }

  std::vector<SpaceView> sources_single(int id, const Shape& space, const char* what) const {
    auto s = in_space(trace(id), space, true);
    if (!s)
      throw NotMatched{
          fmt::format("{} '{}' does not map onto [B, Q, E, D] rows", what, g_.at(id).name)};
    return {*s};
  }

 private:
  const Graph& g_;
  std::vector<int> producer_;
  std::vector<int> uses_;
};

std::string rows_literal(const SpaceView& s, const std::string& data, const std::string& index) {
  return fmt::format("{{{}, {}, {}, {}, {{{}, {}, {}}}, {{{}, {}, {}}}}}", data,
                     index.empty() ? "nullptr" : index, s.view.index_extent, s.view.index_step,
                     s.stride[0], s.stride[1], s.stride[2], s.index_stride[0], s.index_stride[1],
                     s.index_stride[2]);
}

struct Match {
  size_t reduce_node = 0;
  int query = -1;
  SpaceView query_view;
  int bias = -1;
  SpaceView bias_view;
  int weight = -1;
  std::vector<SpaceView> keys;
  std::vector<SpaceView> values;
  Shape space;  // [B, Q, E, D]
  int64_t heads = 0;
  float alpha = 0.2f;
  int z = -1;       // the LeakyRelu output (its scale is the fixed-point kernel's s_z)
  int scores = -1;  // the Softmax input (s_score)
};

Match match(const Graph& g, const Matcher& m, const Node& softmax) {
  auto need = [](bool ok, const std::string& why) {
    if (!ok) throw NotMatched{why};
  };
  need(g.opset >= 13, "Softmax before opset 13 flattens its input");
  const Tensor& s = g.at(softmax.inputs[0]);
  need(s.dtype == DType::kFloat && s.shape.size() >= 3 && s.shape.size() <= 4,
       "scores are not float of rank 3 or 4");
  const int64_t rank = static_cast<int64_t>(s.shape.size());
  const int64_t axis = softmax.attr_i("axis", -1);
  need(axis == -2 || axis == rank - 2, "softmax is not over the keys axis (-2)");
  Match r;
  r.heads = s.shape.back();

  // Scores: MatMul(LeakyRelu(Add(q, keys)), W) [+ bias].
  int score = softmax.inputs[0];
  const Node* p = m.producer(score);
  need(p != nullptr, "scores have no producer");
  if (p->op == "Add") {
    const Node* a = m.producer(p->inputs[0]);
    const Node* b = m.producer(p->inputs[1]);
    const bool first = a != nullptr && a->op == "MatMul";
    const bool second = b != nullptr && b->op == "MatMul";
    need(first || second, "scores are not MatMul + bias");
    score = first ? p->inputs[0] : p->inputs[1];
    r.bias = first ? p->inputs[1] : p->inputs[0];
    need(g.at(r.bias).dtype == DType::kFloat, "score bias is not float");
    p = m.producer(score);
  }
  need(p->op == "MatMul", "scores are not a MatMul");
  r.weight = p->inputs[1];
  const Tensor& w = g.at(r.weight);
  need(w.is_constant() && w.shape.size() == 2 && w.shape[1] == r.heads,
       "score projection is not a constant [D, H]");
  const int z = p->inputs[0];
  r.z = z;
  r.scores = softmax.inputs[0];
  const Node* leaky = m.producer(z);
  need(leaky != nullptr && leaky->op == "LeakyRelu", "score input is not a LeakyRelu");
  r.alpha = leaky->attr_f("alpha", 0.01f);
  const int sum = leaky->inputs[0];
  const Node* add = m.producer(sum);
  need(add != nullptr && add->op == "Add", "LeakyRelu input is not q + keys");
  const Tensor& zt = g.at(sum);
  r.space = zt.shape;
  need(r.space.size() == static_cast<size_t>(rank) && r.space.back() == w.shape[0],
       "q + keys is not [.., Q, E, D]");
  const int64_t d = r.space.back();
  need(d % r.heads == 0, "D is not a multiple of the heads");
  need(s.shape[static_cast<size_t>(rank - 2)] == r.space[static_cast<size_t>(rank - 2)] &&
           r.space[static_cast<size_t>(rank - 2)] <= kernels::kGatv2MaxKeys,
       fmt::format("more than {} keys", kernels::kGatv2MaxKeys));
  const int64_t e = r.space[static_cast<size_t>(rank - 2)];
  // q is the operand broadcast over the keys.
  int qi = -1;
  for (int i = 0; i < 2; ++i) {
    const Shape& os = g.at(add->inputs[static_cast<size_t>(i)]).shape;
    const bool over_keys = os.size() >= 2 && os[os.size() - 2] == 1;
    if (over_keys && e > 1) {
      need(qi < 0, "both operands of q + keys are broadcast over the keys");
      qi = i;
    }
  }
  need(qi >= 0, "no operand of q + keys is broadcast over the keys");
  r.query = add->inputs[static_cast<size_t>(qi)];
  {
    auto qv = Matcher::in_space(m.plain(r.query), r.space, true);
    need(qv.has_value() && qv->stride[2] == 0, "query rows do not map onto [B, Q, D]");
    r.query_view = *qv;
  }
  r.keys = m.sources(add->inputs[static_cast<size_t>(1 - qi)], r.space, "keys");
  if (r.bias >= 0) {
    Shape bias_space = r.space;
    bias_space.back() = r.heads;
    auto bv = Matcher::in_space(m.plain(r.bias), bias_space, false);
    need(bv.has_value(), "score bias does not broadcast to the scores");
    r.bias_view = *bv;
  }

  // Values: ReduceSum(Mul(Unsqueeze(a, -1), Reshape(values, [.., H, D/H])), -3).
  const Node* unsq = m.sole_consumer(softmax.outputs[0]);
  need(unsq != nullptr && unsq->op == "Unsqueeze", "softmax output is not only unsqueezed");
  Shape want = s.shape;
  want.push_back(1);
  need(g.at(unsq->outputs[0]).shape == want, "softmax output is not unsqueezed at the end");
  const Node* mul = m.sole_consumer(unsq->outputs[0]);
  need(mul != nullptr && mul->op == "Mul", "attention weights are not only multiplied");
  const int vr = mul->inputs[0] == unsq->outputs[0] ? mul->inputs[1] : mul->inputs[0];
  const Node* reshape = m.producer(vr);
  need(reshape != nullptr && reshape->op == "Reshape", "values are not split into heads");
  const int vx = reshape->inputs[0];
  Shape split = g.at(vx).shape;
  need(!split.empty() && split.back() == d, "values are not rows of D");
  split.back() = r.heads;
  split.push_back(d / r.heads);
  need(g.at(vr).shape == split, "values are not split into [.., H, D/H]");
  Shape prod = s.shape;
  prod.push_back(d / r.heads);
  need(g.at(mul->outputs[0]).shape == prod, "weighted values are not [.., Q, E, H, D/H]");
  const Node* reduce = m.sole_consumer(mul->outputs[0]);
  need(reduce != nullptr && reduce->op == "ReduceSum" && reduce->attr_i("keepdims", 1) == 0,
       "weighted values are not only summed (keepdims=0)");
  Shape reduced = prod;
  reduced.erase(reduced.end() - 3);
  need(g.at(reduce->outputs[0]).shape == reduced, "the sum is not over the keys axis");
  std::vector<int64_t> axes = reduce->attr_ints("axes");
  if (reduce->inputs.size() > 1 && reduce->inputs[1] >= 0) axes = g.at(reduce->inputs[1]).ints();
  const int64_t prank = static_cast<int64_t>(prod.size());
  need(axes.size() == 1 && (axes[0] == -3 || axes[0] == prank - 3), "the sum is not over axis -3");
  r.values = m.sources(vx, r.space, "values");
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    if (&g.nodes[i] == reduce) r.reduce_node = i;
  }
  return r;
}

// The additive mask bias (mask - 1) * c of the exporter (c > 0), traced back
// through views to the 0/1 mask (uint8 on the fixed-point path): q_gatv2
// keeps a key where it is nonzero. The Sub and Mul are passed through
// before any dtype test: on the fixed-point path (mask - 1) is itself uint8
// (255 where the key is masked) and must not be taken for the mask. Only
// ops that keep every element in place are passed, and the mask must hold as
// many elements as the bias, so the bias's strides address the same
// elements. -1 when the bias is anything else.
int mask_of_bias(const Graph& g, int id) {
  const int64_t elements = g.at(id).elements();
  auto scalar = [&](int c, double want_sign) {
    const Tensor& t = g.at(c);
    if (!t.is_constant() || t.elements() != 1) return false;
    // Integer codes (quantize_graph made the constant int16) times their scale.
    const bool coded = t.dtype != DType::kFloat && t.quant.scale.size() == 1;
    const double v = t.reals().at(0) * (coded ? static_cast<double>(t.quant.scale[0]) : 1.0);
    return want_sign == 0.0 ? std::fabs(v - 1.0) < 1e-3 : v * want_sign > 0.0;
  };
  bool through_sub = false;
  bool through_mul = false;
  for (int depth = 0; depth < 8 && id >= 0; ++depth) {
    const Node* p = nullptr;
    for (const Node& n : g.nodes) {
      if (std::find(n.outputs.begin(), n.outputs.end(), id) != n.outputs.end()) p = &n;
    }
    if (p != nullptr && p->op == "Mul" && !through_mul && p->inputs.size() == 2) {
      const int c = g.at(p->inputs[0]).is_constant() ? 0 : 1;
      if (!scalar(p->inputs[static_cast<size_t>(c)], 1.0)) return -1;  // (mask - 1) * c, c > 0
      id = p->inputs[static_cast<size_t>(1 - c)];
      through_mul = true;
      continue;
    }
    if (p != nullptr && p->op == "Sub" && !through_sub && p->inputs.size() == 2) {
      if (!scalar(p->inputs[1], 0.0)) return -1;  // mask - 1
      id = p->inputs[0];
      through_sub = true;
      continue;
    }
    if (g.at(id).dtype == DType::kUint8) {
      return through_sub && through_mul && g.at(id).elements() == elements ? id : -1;
    }
    if (p == nullptr) return -1;
    if (p->op == "Unsqueeze" || p->op == "Reshape" || p->op == "Squeeze" || p->op == "Identity") {
      id = p->inputs[0];
    } else {
      return -1;
    }
  }
  return -1;
}

std::string qm_literal(const kernels::QuantizedMultiplier& m) {
  return fmt::format("{{{}, {}}}", m.multiplier, m.shift);
}

// A gathered key source whose row depends on the query (the spatial attention's neighbour rows
// per mode) is read for every (query, key) pair that selects it, about E times per row: its wide
// terms M_k(x) once per element, an int32 tensor (scale s_z / 256) the planner places, which the
// kernel reads through QGatv2Rows::wide. Returns the tensor, or -1 where nothing is reused.
int widen_keys_once(Graph& g, const Node& n, const SpaceView& v, int source, int64_t pairs,
                    double scale, const kernels::QuantizedMultiplier& m) {
  const Tensor& src = g.at(source);
  const bool per_query = v.stride[1] != 0 || v.index_stride[1] != 0;
  if (v.view.index < 0 || !per_query || src.is_constant() || src.elements() * 2 > pairs) return -1;
  Tensor wide = src;
  std::string base = src.name;
  if (base.size() > 6 && base.compare(base.size() - 6, 6, "/int16") == 0)
    base.resize(base.size() - 6);
  wide.name = base + "/int32";  // the layer report's suffix for the same values, widened
  wide.kind = TensorKind::kIntermediate;
  wide.data.clear();
  wide.dtype = DType::kInt32;
  wide.quant.storage = DType::kInt32;
  wide.quant.scale = {static_cast<float>(scale)};
  const int64_t elements = src.elements();
  const DType t = src.dtype;
  const int wid = g.add_tensor(std::move(wide));
  Node c;
  c.name = n.name + "/wide_keys";
  c.op = "I2xGatv2WideKeys";
  c.inputs = {source};
  c.outputs = {wid};
  c.in_init = n.in_init;
  c.call.headers = {"q_gatv2_attention_vec"};
  c.call.emit = [=](const std::vector<std::string>& in, const std::vector<std::string>& out) {
    return fmt::format(
        "i2x::kernels::q_gatv2_widen_keys_vec({}, {}, {}, {});", elements, in[0],
        fmt::format("i2x::kernels::QuantizedMultiplier{{{}, {}}}", m.multiplier, m.shift), out[0]);
  };
  c.call.host = [=](const std::vector<const void*>& in, const std::vector<void*>& out) {
    auto* y = static_cast<int32_t*>(out[0]);
    for (int64_t i = 0; i < elements; ++i) {
      const int32_t x = t == DType::kInt8 ? static_cast<const int8_t*>(in[0])[i]
                                          : static_cast<const int16_t*>(in[0])[i];
      y[i] = kernels::multiply_by_quantized_multiplier(x, m);
    }
  };
  g.nodes.push_back(std::move(c));
  return wid;
}

// rows_literal with the key source's wide terms (QGatv2Rows::wide) where it has them.
std::string q_rows_literal(const SpaceView& s, const std::string& data, const std::string& index,
                           const std::string& wide) {
  std::string r = rows_literal(s, data, index);
  if (!wide.empty()) r.insert(r.size() - 1, ", " + wide);
  return r;
}

// The fixed-point lowering: q_gatv2_attention_vec (the reference's bits at
// the build's SIMD width, q_gatv2_attention_vec.h) with the multipliers of the
// operands' scales, the score weight int8 per head, the mask from the bias.
void lower_gatv2_fixed(Graph& g, Node& n, const Match& r, int64_t b, int64_t q, int64_t e,
                       int64_t d) {
  auto fail = [&](const std::string& why) {
    throw GenerationError(fmt::format("node '{}' (I2xGatv2): fixed point: {}", n.name, why));
  };
  auto scale = [&](int id) {
    const Tensor& t = g.at(id);
    if (t.quant.scale.empty()) fail("tensor '" + t.name + "' has no scale");
    return static_cast<double>(t.quant.scale[0]);
  };
  // The score bias: the exporter's additive 0/1 mask becomes q_gatv2's
  // mask; a constant bias becomes int16 codes at the scores' scale.
  bool masked = false;
  int bias = -1;
  if (n.inputs[1] >= 0) {
    const int mask = mask_of_bias(g, n.inputs[1]);
    const Tensor& bt = g.at(n.inputs[1]);
    if (mask >= 0) {
      if (r.bias_view.stride[3] != 0) fail("the mask differs between heads");
      n.inputs[1] = mask;
      masked = true;
    } else if (bt.is_constant() && bt.dtype == DType::kFloat) {
      const double ss0 = scale(r.scores);
      Tensor c = bt;
      c.name += "/int16_scores";
      c.dtype = DType::kInt16;
      const std::vector<double> v = bt.reals();
      c.data.assign(v.size() * 2, 0);
      for (size_t i = 0; i < v.size(); ++i) {
        const double code = std::clamp(std::nearbyint(v[i] / ss0), -32767.0, 32767.0);
        const auto q16 = static_cast<int16_t>(code);
        std::memcpy(c.data.data() + 2 * i, &q16, 2);
      }
      bias = g.add_tensor(std::move(c));
      n.inputs[1] = bias;
    } else {
      fail("the score bias is neither the exporter's 0/1 mask nor a constant");
    }
  }
  if (g.at(n.inputs[2]).dtype == DType::kFloat)
    n.inputs[2] = quantize_weight_int8(g, n.inputs[2], false);
  const Tensor& w = g.at(n.inputs[2]);
  // A constant row source (the exporter's value bias): int16 codes.
  for (size_t i : {size_t{3}, size_t{5}, size_t{7}, size_t{9}}) {
    if (n.inputs[i] >= 0 && g.at(n.inputs[i]).is_constant() &&
        g.at(n.inputs[i]).dtype == DType::kFloat)
      n.inputs[i] = quantize_constant_int16(g, n.inputs[i]);
  }
  // Two key (or value) sources of int8 and int16: the int8 one widened
  // (a Cast: the same codes, the same scale), as the kernel takes one type.
  for (size_t first : {size_t{3}, size_t{7}}) {
    const size_t second = first + 2;
    if (n.inputs[second] < 0 || g.at(n.inputs[first]).dtype == g.at(n.inputs[second]).dtype)
      continue;
    const size_t narrow = g.at(n.inputs[first]).dtype == DType::kInt8 ? first : second;
    Tensor wide = g.at(n.inputs[narrow]);
    wide.name += "/int16";
    wide.kind = TensorKind::kIntermediate;
    wide.data.clear();
    wide.quant.storage = DType::kInt16;
    const int wid = g.add_tensor(std::move(wide));
    Node c;
    c.name = n.name + "/widen" + std::to_string(narrow);
    c.op = "Cast";
    c.inputs = {n.inputs[narrow]};
    c.outputs = {wid};
    c.in_init = n.in_init;
    c.attributes["to"].i = static_cast<int64_t>(DType::kInt16);
    lower_node(g, c);
    g.nodes.push_back(std::move(c));
    n.inputs[narrow] = wid;
  }
  const DType tq = g.at(n.inputs[0]).dtype;
  const DType tk = g.at(n.inputs[3]).dtype;
  const DType tv = g.at(n.inputs[7]).dtype;
  const Tensor& out = g.at(n.outputs[0]);
  if (out.quant.storage == DType::kUndefined) fail("the output has no quantization parameters");
  const DType to = out.quant.storage;
  const double sz = scale(r.z);
  const double ss = scale(r.scores);
  const double so = scale(n.outputs[0]);
  namespace k = kernels;
  const auto q_to_wide = k::quantize_multiplier(scale(n.inputs[0]) * 256.0 / sz);
  k::QuantizedMultiplier k_to_wide[2] = {};
  k::QuantizedMultiplier v_to_wide[2] = {};
  for (int i = 0; i < 2; ++i) {
    if (n.inputs[3 + 2 * i] >= 0)
      k_to_wide[i] = k::quantize_multiplier(scale(n.inputs[3 + 2 * i]) * 256.0 / sz);
    if (n.inputs[7 + 2 * i] >= 0)
      v_to_wide[i] = k::quantize_multiplier(scale(n.inputs[7 + 2 * i]) * 256.0 / (32767.0 * so));
  }
  // inputs 11, 12: the key sources' wide terms where they are made once (widen_keys_once).
  n.inputs.resize(13, -1);
  for (size_t i = 0; i < r.keys.size() && i < 2; ++i) {
    n.inputs[11 + i] = widen_keys_once(g, n, r.keys[i], n.inputs[3 + 2 * i], b * q * e * d,
                                       sz / 256.0, k_to_wide[i]);
  }
  std::string score_requant;
  for (int64_t h = 0; h < r.heads; ++h) {
    const auto m = k::quantize_multiplier(sz * static_cast<double>(w.quant.scale.at(h)) / ss);
    score_requant += qm_literal(m) + ", ";
  }
  const auto alpha = k::quantize_multiplier(static_cast<double>(r.alpha));
  const auto softmax = k::quantize_multiplier(ss * 4096.0);
  Tensor& o = g.at(n.outputs[0]);
  o.dtype = to;
  n.call = KernelCall{};
  n.call.headers = {"q_gatv2_attention_vec"};
  const bool has_bias = bias >= 0;
  const std::string cq = dtype_cpp_type(tq);
  const std::string ck = dtype_cpp_type(tk);
  const std::string cv = dtype_cpp_type(tv);
  const std::string co = dtype_cpp_type(to);
  n.call.emit = [=](const std::vector<std::string>& in, const std::vector<std::string>& out_ptr) {
    std::string ops = fmt::format("i2x::kernels::QGatv2Operands<{}, {}>{{{{", ck, cv);
    for (size_t i = 0; i < 2; ++i) {
      ops += i < r.keys.size() ? q_rows_literal(r.keys[i], in[3 + 2 * i], in[4 + 2 * i], in[11 + i])
                               : "{}";
      ops += i == 0 ? ", " : "";
    }
    ops += fmt::format("}}, {}, {{", r.keys.size());
    for (size_t i = 0; i < 2; ++i) {
      ops += i < r.values.size() ? rows_literal(r.values[i], in[7 + 2 * i], in[8 + 2 * i]) : "{}";
      ops += i == 0 ? ", " : "";
    }
    ops += fmt::format("}}, {}}}", r.values.size());
    const auto& bs = r.bias_view.stride;
    const std::string shape =
        masked ? fmt::format(
                     "i2x::kernels::QGatv2Shape{{{}, {}, {}, {{{}, {}}}, {{{}, {}, {}}}, {{0, 0, "
                     "0, 0}}}}",
                     b, q, e, r.query_view.stride[0], r.query_view.stride[1], bs[0], bs[1], bs[2])
               : fmt::format(
                     "i2x::kernels::QGatv2Shape{{{}, {}, {}, {{{}, {}}}, {{0, 0, 0}}, {{{}, {}, "
                     "{}, {}}}}}",
                     b, q, e, r.query_view.stride[0], r.query_view.stride[1], bs[0], bs[1], bs[2],
                     bs[3]);
    return fmt::format(
        "{{\n  static constexpr i2x::kernels::QuantizedMultiplier kScore[] = {{{}}};\n"
        "  index_errors_ += i2x::kernels::q_gatv2_attention_vec<{}, {}, {}, {}, {}, {}>(\n    "
        "{},\n    "
        "{},\n    {},\n    {}, {}, {},\n    i2x::kernels::QGatv2Params{{{}, {{{}, {}}}, {}, "
        "kScore, i2x::kernels::QSoftmax{{{}}}, {{{}, {}}}}},\n    {});\n}}",
        score_requant, d, r.heads, cq, ck, cv, co, shape, in[0], ops, in[2],
        masked ? fmt::format("reinterpret_cast<const std::uint8_t*>({})", in[1]) : "nullptr",
        has_bias ? in[1] : "nullptr", qm_literal(q_to_wide), qm_literal(k_to_wide[0]),
        qm_literal(k_to_wide[1]), qm_literal(alpha), qm_literal(softmax), qm_literal(v_to_wide[0]),
        qm_literal(v_to_wide[1]), out_ptr[0]);
  };
}

}  // namespace

void fuse_gatv2_attention(Graph& g, PassStats* stats) {
  std::vector<std::pair<size_t, Match>> found;
  {
    const Matcher m(g);
    for (const Node& n : g.nodes) {
      if (n.op != "Softmax") continue;
      try {
        Match r = match(g, m, n);
        stats->attention.push_back(fmt::format(
            "{}: fused (B {}, Q {}, E {}, D {}, H {}; {} key and {} value sources{})", n.name,
            r.space.size() == 4 ? r.space[0] : 1, r.space[r.space.size() - 3],
            r.space[r.space.size() - 2], r.space.back(), r.heads, r.keys.size(), r.values.size(),
            std::any_of(r.keys.begin(), r.keys.end(),
                        [](const SpaceView& s) { return s.view.index >= 0; })
                ? ", gathered"
                : ""));
        found.emplace_back(r.reduce_node, std::move(r));
      } catch (const NotMatched& e) {
        stats->attention.push_back(
            fmt::format("{}: not fused, unfused ops kept: {}", n.name, e.why));
      }
    }
  }
  // Not a structured binding: clang 14 (the fuzz build) cannot capture one in the lambda below.
  for (auto& entry : found) {
    const Match& r = entry.second;
    Node& n = g.nodes[entry.first];
    const std::string name = n.name;
    const int out = n.outputs[0];
    Node f;
    f.name = name + "/gatv2";
    f.op = "I2xGatv2";
    f.outputs = {out};
    // inputs: query, bias, weight, then (data, index) per key source, then per value source.
    f.inputs = {r.query, r.bias, r.weight};
    for (const auto* list : {&r.keys, &r.values}) {
      for (size_t i = 0; i < 2; ++i) {
        f.inputs.push_back(i < list->size() ? (*list)[i].view.base : -1);
        f.inputs.push_back(i < list->size() ? (*list)[i].view.index : -1);
      }
    }
    const Shape space = r.space;
    const int64_t b = space.size() == 4 ? space[0] : 1;
    const int64_t q = space[space.size() - 3];
    const int64_t e = space[space.size() - 2];
    const int64_t d = space.back();
    f.call.emit = [r, b, q, e, d](const std::vector<std::string>& in,
                                  const std::vector<std::string>& out_ptr) {
      std::string ops = "i2x::kernels::Gatv2Operands{{";
      for (size_t i = 0; i < 2; ++i) {
        ops += i < r.keys.size() ? rows_literal(r.keys[i], in[3 + 2 * i], in[4 + 2 * i]) : "{}";
        ops += i == 0 ? ", " : "";
      }
      ops += fmt::format("}}, {}, {{", r.keys.size());
      for (size_t i = 0; i < 2; ++i) {
        ops += i < r.values.size() ? rows_literal(r.values[i], in[7 + 2 * i], in[8 + 2 * i]) : "{}";
        ops += i == 0 ? ", " : "";
      }
      ops += fmt::format("}}, {}}}", r.values.size());
      const auto& bs = r.bias_view.stride;
      const std::string shape = fmt::format(
          "i2x::kernels::Gatv2Shape{{{}, {}, {}, {{{}, {}}}, {{{}, {}, {}, {}}}, {:a}f}}", b, q, e,
          r.query_view.stride[0], r.query_view.stride[1], bs[0], bs[1], bs[2], bs[3],
          static_cast<double>(r.alpha));
      return fmt::format(
          "index_errors_ += i2x::kernels::gatv2_attention_f32<{}, {}>(\n    {},\n    {},\n    "
          "{},\n    {}, {}, {});",
          d, r.heads, shape, in[0], ops, in[2], in[1].empty() ? "nullptr" : in[1], out_ptr[0]);
    };
    f.lower_fixed = [r, b, q, e, d](Graph& gg, Node& node) {
      lower_gatv2_fixed(gg, node, r, b, q, e, d);
    };
    n = std::move(f);
    ++stats->fused;
  }
}

}  // namespace i2x::codegen
