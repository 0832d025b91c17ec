// GATv2 attention canonicalisation, before fuse_gatv2_attention: rewrites the
// common ways other exporters write the block into the one form the fusion
// matches,
//   z = LeakyRelu(q + keys); s = MatMul(z, W[D, H]) [+ bias]; a = Softmax(s, -2)
//   out = ReduceSum(Mul(Unsqueeze(a, -1), Reshape(values, [.., E, H, D/H])), -3)
// Recognised, in any combination:
//  - heads split before the score: ReduceSum(Mul(LeakyRelu(z)[.., H, D/H],
//    a[H, D/H]), -1) (LeakyRelu before or after the split, keepdims 0 or 1)
//    is MatMul(LeakyRelu(z), W) with the block-diagonal W[d, h] = a[h, d - h D/H];
//  - keys-major layouts (softmax and value sum over the axis before the
//    queries): the two axes are swapped (q and keys by a view, as each is
//    broadcast over one of them; the bias by a Transpose);
//  - the mask as an additive bias of the scores (before or after the head
//    reduction's kept axis is dropped) or applied by Where(c, -big, s) /
//    Where(c, s, -big), which becomes s + Where(c, -big, 0): the same scores
//    (x + 0 is x, x + -inf is -inf; a finite -big is a key the softmax drops).
// A Softmax that is none of these, or already canonical, is left alone (the
// committed model's graph is untouched); the fusion's report line says why
// one does not fuse. The rewritten chain replaces the old one (dead code
// elimination drops it) and carries the old Softmax's name.
#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <optional>

#include "i2x/codegen/ops.h"
#include "i2x/codegen/passes.h"
#include "i2x/kernels/gatv2.h"

namespace i2x::codegen {
namespace {

using Shape = std::vector<int64_t>;

int64_t normalize_axis(int64_t axis, int64_t rank) { return axis < 0 ? axis + rank : axis; }

// The axes input (opset 13+) or attribute of a reduction / Unsqueeze.
std::vector<int64_t> axes_of(const Graph& g, const Node& n) {
  if (n.inputs.size() > 1 && n.inputs[1] >= 0 && g.at(n.inputs[1]).is_constant()) {
    return g.at(n.inputs[1]).ints();
  }
  return n.attr_ints("axes");
}

std::optional<double> scalar_constant(const Graph& g, int id) {
  const Tensor& t = g.at(id);
  if (!t.is_constant() || t.dtype != DType::kFloat || t.elements() < 1) return std::nullopt;
  const std::vector<double> v = t.reals();
  for (double x : v) {
    if (x != v[0]) return std::nullopt;
  }
  return v[0];
}

struct Found {
  std::string why;          // empty: rewrite
  bool gatv2_like = false;  // a LeakyRelu score was found: worth a report line
  size_t reduce_node = 0;
  int q = -1, k = -1;  // the operands of the sum (either order)
  bool keys_major = false;
  int64_t rank = 0;  // of the sum [.., P0, P1, D]
  float alpha = 0.2f;
  int weight = -1;              // [D, H] constant, or -1: block-diagonal from `head_weight`
  int head_weight = -1;         // [H, D/H] (any broadcast of it)
  int bias = -1;                // additive, of the scores' shape (up to broadcast)
  bool bias_kept_axis = false;  // bias has the kept [.., H, 1] axis
  int where_cond = -1;  // Where's condition; the bias is Where(c, fill, 0) / Where(c, 0, fill)
  bool where_fill_first = true;
  float where_fill = 0;
  int values = -1;  // the tensor reshaped into heads
  int64_t heads = 0, d = 0;
  std::vector<std::string> forms;
};

Found no(const std::string& why) {
  Found f;
  f.why = why;
  return f;
}

Found find(const Graph& g, const GraphUses& m, size_t softmax_index) {
  const Node& softmax = g.nodes[softmax_index];
  if (g.opset < 13) return no("opset < 13");
  const int scores = softmax.inputs[0];
  const Shape& ss = g.at(scores).shape;
  Found f;
  // Mask: Add(core, bias) or Where(cond, fill, core) / Where(cond, core, fill).
  int core = scores;
  const Node* p = m.producer(scores);
  auto is_core = [&](int id) {
    const Node* c = m.producer(id);
    return c != nullptr && (c->op == "MatMul" || c->op == "ReduceSum");
  };
  if (p != nullptr && p->op == "Add" && p->inputs.size() == 2) {
    const int i = is_core(p->inputs[0]) ? 0 : (is_core(p->inputs[1]) ? 1 : -1);
    if (i < 0) return no("scores are not a score projection plus a mask");
    core = p->inputs[static_cast<size_t>(i)];
    f.bias = p->inputs[static_cast<size_t>(1 - i)];
    if (g.at(f.bias).shape.size() != ss.size()) return no("mask rank differs from the scores'");
  } else if (p != nullptr && p->op == "Where" && p->inputs.size() == 3) {
    const int i = is_core(p->inputs[1]) ? 1 : (is_core(p->inputs[2]) ? 2 : -1);
    if (i < 0) return no("Where does not select the scores");
    const auto fill = scalar_constant(g, p->inputs[static_cast<size_t>(3 - i)]);
    if (!fill || !(*fill <= -1e4)) return no("Where's other operand is not a constant <= -1e4");
    core = p->inputs[static_cast<size_t>(i)];
    f.where_cond = p->inputs[0];
    f.where_fill_first = i == 2;
    f.where_fill = static_cast<float>(*fill);
    if (g.at(f.where_cond).shape.size() != ss.size()) return no("Where's condition rank differs");
    f.forms.push_back("Where mask");
  }
  // The score projection: MatMul(LeakyRelu(sum), W) or the heads-split ReduceSum.
  const Node* c = m.producer(core);
  int sum = -1;
  bool keepdim = false;
  if (c != nullptr && c->op == "MatMul") {
    const Tensor& w = g.at(c->inputs[1]);
    if (!w.is_constant() && g.at(c->inputs[0]).dtype == DType::kFloat) {
      return no(
          "dot-product attention (scores are a MatMul of two activations): no fused kernel for it "
          "yet");
    }
    if (!w.is_constant() || w.shape.size() != 2) return no("score weight is not a constant [D, H]");
    f.weight = c->inputs[1];
    f.heads = w.shape[1];
    const Node* l = m.producer(c->inputs[0]);
    if (l == nullptr || l->op != "LeakyRelu") return no("score input is not a LeakyRelu");
    f.alpha = l->attr_f("alpha", 0.01f);
    sum = l->inputs[0];
  } else if (c != nullptr && c->op == "ReduceSum") {
    const Node* mul = m.producer(c->inputs[0]);
    const Shape& ms = g.at(c->inputs[0]).shape;
    const auto axes = axes_of(g, *c);
    if (axes.size() != 1 || normalize_axis(axes[0], static_cast<int64_t>(ms.size())) !=
                                static_cast<int64_t>(ms.size()) - 1) {
      return no("score sum is not over the last axis");
    }
    keepdim = c->attr_i("keepdims", 1) != 0;
    if (mul == nullptr || mul->op != "Mul") return no("score sum is not of a product");
    int z4 = -1;
    for (int i = 0; i < 2; ++i) {
      const Tensor& a = g.at(mul->inputs[static_cast<size_t>(i)]);
      if (a.is_constant() && a.elements() == ms[ms.size() - 1] * ms[ms.size() - 2]) {
        f.head_weight = mul->inputs[static_cast<size_t>(i)];
        z4 = mul->inputs[static_cast<size_t>(1 - i)];
      }
    }
    if (f.head_weight < 0 || g.at(z4).shape != ms) return no("score product is not z * a[H, D/H]");
    f.heads = ms[ms.size() - 2];
    // LeakyRelu then Reshape into heads, or Reshape then LeakyRelu.
    const Node* a = m.producer(z4);
    const Node* b = a == nullptr ? nullptr : m.producer(a->inputs[0]);
    const Node* leaky = a != nullptr && a->op == "LeakyRelu" ? a : b;
    const Node* split = a != nullptr && a->op == "Reshape" ? a : b;
    if (leaky == nullptr || split == nullptr || leaky->op != "LeakyRelu" ||
        split->op != "Reshape") {
      return no("score product is not of LeakyRelu(z) split into heads");
    }
    f.alpha = leaky->attr_f("alpha", 0.01f);
    sum = (leaky == a ? split : leaky)->inputs[0];
    f.forms.push_back(keepdim ? "heads split (keepdims)" : "heads split");
  } else {
    return no("scores are not a MatMul or a heads-split ReduceSum");
  }
  f.gatv2_like = true;
  auto no = [](const std::string& why) {
    Found r;
    r.why = why;
    r.gatv2_like = true;
    return r;
  };
  const Node* add = m.producer(sum);
  if (add == nullptr || add->op != "Add") return no("LeakyRelu input is not q + keys");
  const Shape& zs = g.at(sum).shape;
  f.rank = static_cast<int64_t>(zs.size());
  f.d = zs.back();
  if (f.rank < 3 || f.rank > 4) return no("q + keys is not of rank 3 or 4");
  Shape want = zs;
  want.back() = f.heads;
  if (keepdim) want.push_back(1);
  if (ss != want) return no("scores are not [.., P0, P1, H]");
  const int64_t axis = normalize_axis(softmax.attr_i("axis", -1), static_cast<int64_t>(ss.size()));
  if (axis != f.rank - 2 && axis != f.rank - 3) return no("softmax is over neither node axis");
  f.keys_major = axis == f.rank - 3;
  if (f.keys_major) f.forms.push_back("keys-major");
  if (f.where_cond < 0 && f.bias >= 0 && keepdim) f.bias_kept_axis = true;
  if (f.weight >= 0 && !f.keys_major && f.where_cond < 0) return no("already canonical");
  if (f.d % f.heads != 0 || f.d % 16 != 0) return no("D is not a multiple of 16 and of the heads");
  if (zs[static_cast<size_t>(axis)] > kernels::kGatv2MaxKeys) {
    return no(fmt::format("more than {} keys", kernels::kGatv2MaxKeys));
  }
  // Each operand of the sum is broadcast over one of the node axes.
  const Shape& s0 = g.at(add->inputs[0]).shape;
  const Shape& s1 = g.at(add->inputs[1]).shape;
  if (static_cast<int64_t>(s0.size()) != f.rank || static_cast<int64_t>(s1.size()) != f.rank) {
    return no("q and keys are not of the sum's rank");
  }
  const size_t p0 = static_cast<size_t>(f.rank - 3), p1 = static_cast<size_t>(f.rank - 2);
  if (!((s0[p0] == 1 || s0[p1] == 1) && (s1[p0] == 1 || s1[p1] == 1))) {
    return no("an operand of q + keys varies over both node axes");
  }
  f.q = add->inputs[0];
  f.k = add->inputs[1];
  // Values: [Unsqueeze(-1)] -> Mul(., Reshape(v, [.., H, D/H])) -> ReduceSum(keys axis).
  int weights = softmax.outputs[0];
  int next = m.sole_consumer(weights);
  if (next < 0) return no("softmax output has other uses");
  if (!keepdim) {
    const Node& u = g.nodes[static_cast<size_t>(next)];
    const auto ax = axes_of(g, u);
    if (u.op != "Unsqueeze" || ax.size() != 1 ||
        normalize_axis(ax[0], static_cast<int64_t>(ss.size()) + 1) !=
            static_cast<int64_t>(ss.size())) {
      return no("softmax output is not unsqueezed at the end");
    }
    weights = u.outputs[0];
    next = m.sole_consumer(weights);
    if (next < 0) return no("attention weights have other uses");
  }
  const Node& mul = g.nodes[static_cast<size_t>(next)];
  if (mul.op != "Mul") return no("attention weights are not multiplied by the values");
  const int vr = mul.inputs[0] == weights ? mul.inputs[1] : mul.inputs[0];
  const Node* reshape = m.producer(vr);
  if (reshape == nullptr || reshape->op != "Reshape") return no("values are not split into heads");
  f.values = reshape->inputs[0];
  const Shape& vs = g.at(vr).shape;
  if (vs.size() < 3 || vs.back() != f.d / f.heads || vs[vs.size() - 2] != f.heads) {
    return no("values are not split into [.., H, D/H]");
  }
  // Values vary only over the keys axis (right-aligned with [.., P0, P1, H, D/H]).
  const int64_t off = f.rank + 1 - static_cast<int64_t>(vs.size());
  const int64_t qaxis = f.keys_major ? f.rank - 2 : f.rank - 3;
  if (qaxis - off >= 0 && vs[static_cast<size_t>(qaxis - off)] != 1) {
    return no("values vary over the queries axis");
  }
  Shape prod = zs;
  prod.back() = f.heads;
  prod.push_back(f.d / f.heads);
  if (g.at(mul.outputs[0]).shape != prod) return no("weighted values are not [.., P0, P1, H, D/H]");
  const int red = m.sole_consumer(mul.outputs[0]);
  if (red < 0) return no("weighted values have other uses");
  const Node& reduce = g.nodes[static_cast<size_t>(red)];
  const auto rax = axes_of(g, reduce);
  if (reduce.op != "ReduceSum" || reduce.attr_i("keepdims", 1) != 0 || rax.size() != 1 ||
      normalize_axis(rax[0], f.rank + 1) != axis) {
    return no("weighted values are not summed over the keys axis (keepdims 0)");
  }
  f.reduce_node = static_cast<size_t>(red);
  return f;
}

// Appends lowered nodes of the canonical chain.
class Builder {
 public:
  Builder(Graph& g, std::string prefix) : g_(g), prefix_(std::move(prefix)) {}

  int node(const std::string& op, std::vector<int> inputs, std::map<std::string, Attribute> attrs,
           int out = -1, const std::string& name = "") {
    Node n;
    n.name = name.empty() ? fmt::format("{}/{}{}", prefix_, op, chain.size()) : name;
    n.op = op;
    n.inputs = std::move(inputs);
    n.attributes = std::move(attrs);
    if (out < 0) {
      Tensor t;
      t.name = n.name + ":0";
      out = g_.add_tensor(std::move(t));
    }
    n.outputs = {out};
    lower_node(g_, n);
    chain.push_back(std::move(n));
    return out;
  }
  template <class T>
  int constant(DType dtype, Shape shape, const std::vector<T>& values) {
    Tensor t;
    t.name = fmt::format("{}/const{}", prefix_, constants_++);
    t.dtype = dtype;
    t.shape = std::move(shape);
    t.shape_known = true;
    t.kind = TensorKind::kConstant;
    t.data.resize(values.size() * sizeof(T));
    std::memcpy(t.data.data(), values.data(), t.data.size());
    return g_.add_tensor(std::move(t));
  }
  int shape(const Shape& s) { return constant(DType::kInt64, {static_cast<int64_t>(s.size())}, s); }
  int reshape(int id, const Shape& s) { return node("Reshape", {id, shape(s)}, {}); }

  std::vector<Node> chain;

 private:
  Graph& g_;
  std::string prefix_;
  int constants_ = 0;
};

Attribute attr_i(int64_t v) {
  Attribute a;
  a.i = v;
  return a;
}

// The block-diagonal [D, H] weight of per-head a[H, D/H].
std::vector<float> block_diagonal(const Tensor& a, int64_t d, int64_t heads) {
  const std::vector<double> v = a.reals();
  const int64_t hd = d / heads;
  std::vector<float> w(static_cast<size_t>(d * heads), 0.0f);
  for (int64_t h = 0; h < heads; ++h) {
    for (int64_t j = 0; j < hd; ++j) {
      w[static_cast<size_t>((h * hd + j) * heads + h)] =
          static_cast<float>(v[static_cast<size_t>(h * hd + j)]);
    }
  }
  return w;
}

std::vector<Node> rewrite(Graph& g, const Found& f, const Node& softmax, int out) {
  Builder b(g, softmax.name + "/canonical");
  const size_t p0 = static_cast<size_t>(f.rank - 3), p1 = static_cast<size_t>(f.rank - 2);
  auto swapped = [&](Shape s) {
    if (f.keys_major) std::swap(s[p0], s[p1]);
    return s;
  };
  // q and keys in [.., Q, E, D]: each is broadcast over one node axis, so a view swaps them.
  auto operand = [&](int id) { return f.keys_major ? b.reshape(id, swapped(g.at(id).shape)) : id; };
  const int q = operand(f.q);
  const int k = operand(f.k);
  const int sum = b.node("Add", {q, k}, {});
  Attribute alpha;
  alpha.f = f.alpha;
  const int z = b.node("LeakyRelu", {sum}, {{"alpha", alpha}});
  int weight = f.weight;
  if (weight < 0) {
    weight = b.constant(DType::kFloat, {f.d, f.heads},
                        block_diagonal(g.at(f.head_weight), f.d, f.heads));
  }
  int s = b.node("MatMul", {z, weight}, {});
  Shape score_shape = g.at(s).shape;  // [.., Q, E, H]
  int bias = -1;
  if (f.where_cond >= 0) {
    const int fill = b.constant(DType::kFloat, {}, std::vector<float>{f.where_fill});
    const int zero = b.constant(DType::kFloat, {}, std::vector<float>{0.0f});
    bias = b.node(
        "Where", {f.where_cond, f.where_fill_first ? fill : zero, f.where_fill_first ? zero : fill},
        {});
  } else if (f.bias >= 0) {
    bias = f.bias;
  }
  if (bias >= 0) {
    if (f.bias_kept_axis) {
      Shape bs = g.at(bias).shape;
      bs.pop_back();
      bias = b.reshape(bias, bs);
    }
    if (f.keys_major) {
      std::vector<int64_t> perm;
      for (int64_t i = 0; i < static_cast<int64_t>(g.at(bias).shape.size()); ++i) perm.push_back(i);
      std::swap(perm[p0], perm[p1]);
      Attribute pa;
      pa.ints = perm;
      bias = b.node("Transpose", {bias}, {{"perm", pa}});
    }
    s = b.node("Add", {s, bias}, {});
  }
  const int a = b.node("Softmax", {s}, {{"axis", attr_i(-2)}}, -1, softmax.name);
  const int u = b.node("Unsqueeze", {a, b.shape({-1})}, {});
  // Values as [.., E, D] rows (heads concatenated), then split into heads.
  Shape rows(score_shape.begin(), score_shape.end() - 1);  // [.., Q, E]
  rows.erase(rows.end() - 2);                              // [.., E]
  rows.push_back(f.d);
  Shape split = rows;
  split.back() = f.heads;
  split.push_back(f.d / f.heads);
  int64_t row_elements = 1;
  for (int64_t x : rows) row_elements *= x;
  if (g.at(f.values).elements() != row_elements) {
    throw GenerationError("values are not one row per key");
  }
  const int v = b.reshape(b.reshape(f.values, rows), split);
  const int weighted = b.node("Mul", {u, v}, {});
  b.node("ReduceSum", {weighted, b.shape({-3})}, {{"keepdims", attr_i(0)}}, out);
  return std::move(b.chain);
}

}  // namespace

void canonicalize_gatv2_attention(Graph& g, PassStats* stats) {
  std::vector<std::pair<size_t, std::vector<Node>>> rewrites;
  {
    const GraphUses m(g);
    std::vector<std::pair<size_t, Found>> found;
    for (size_t i = 0; i < g.nodes.size(); ++i) {
      if (g.nodes[i].op != "Softmax") continue;
      Found f = find(g, m, i);
      if (f.why.empty()) {
        found.emplace_back(i, std::move(f));
      } else if (f.gatv2_like && f.why != "already canonical") {
        stats->canonicalised.push_back(
            fmt::format("{}: not rewritten: {}", g.nodes[i].name, f.why));
      }
    }
    for (auto& [i, f] : found) {
      const Node& reduce = g.nodes[f.reduce_node];
      const std::string name = g.nodes[i].name;
      try {
        rewrites.emplace_back(f.reduce_node, rewrite(g, f, g.nodes[i], reduce.outputs[0]));
      } catch (const GenerationError& e) {
        stats->canonicalised.push_back(fmt::format("{}: kept as exported: {}", name, e.what()));
        continue;
      }
      std::string forms;
      for (const std::string& s : f.forms) forms += (forms.empty() ? "" : ", ") + s;
      stats->canonicalised.push_back(
          fmt::format("{}: rewritten to the fused form ({})", name, forms));
    }
  }
  if (rewrites.empty()) return;
  std::vector<Node> nodes;
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    auto it =
        std::find_if(rewrites.begin(), rewrites.end(), [&](const auto& r) { return r.first == i; });
    if (it == rewrites.end()) {
      nodes.push_back(std::move(g.nodes[i]));
      continue;
    }
    for (Node& n : it->second) nodes.push_back(std::move(n));
  }
  g.nodes = std::move(nodes);
  eliminate_dead_nodes(g, stats);
}

}  // namespace i2x::codegen
