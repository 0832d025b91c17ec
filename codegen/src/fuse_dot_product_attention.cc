// Scaled dot-product attention fusion, as PyTorch exports
// torch.nn.MultiheadAttention (and so TransformerEncoderLayer): from each
// Softmax over the last axis of [B, Q, E] scores,
//   s = MatMul(q, kT) [* c | / c] [+ bias]; a = Softmax(s, -1); out = MatMul(a, v)
// with q [B, Q, Dk], kT [B, Dk, E], v [B, E, Dv] (B = batch x heads), c a
// constant scalar and the bias (the key padding mask) of rank 3, each dim 1 or
// the scores'. The chain becomes one I2xSdpa call (runtime/kernels/.../sdpa.h)
// that keeps one block of queries' scores on the stack. Anything else stays
// unfused; where the scores are a MatMul of two activations but the rest
// differs, the report's attention list says why.
#include <fmt/format.h>

#include <algorithm>

#include "i2x/codegen/passes.h"
#include "i2x/kernels/sdpa.h"

namespace i2x::codegen {
namespace {

using Shape = std::vector<int64_t>;

struct NotMatched {
  std::string why;
};

struct Sdpa {
  size_t value_node = 0;
  int q = -1, kt = -1, v = -1, bias = -1;
  int64_t b = 0, queries = 0, keys = 0, key_dim = 0, value_dim = 0;
  float scale = 1.0f;
  int64_t bias_stride[3] = {0, 0, 0};
};

float scalar(const Graph& g, int id) {
  const Tensor& t = g.at(id);
  if (!t.is_constant() || t.dtype != DType::kFloat || t.elements() != 1) {
    throw NotMatched{"the scale is not a constant scalar"};
  }
  return t.as<float>()[0];
}

// Throws NotMatched once the scores are known to be a MatMul of two
// activations; returns false before (not dot-product attention at all).
bool match(const Graph& g, const GraphUses& u, size_t softmax_index, Sdpa* r) {
  const Node& softmax = g.nodes[softmax_index];
  const Shape& ss = g.at(softmax.inputs[0]).shape;
  if (ss.size() != 3 || g.at(softmax.inputs[0]).dtype != DType::kFloat) return false;
  const int64_t axis = softmax.attr_i("axis", -1);
  int x = softmax.inputs[0];
  // Peel the bias, then the scale, down to the score MatMul.
  const Node* p = u.producer(x);
  auto is_scores = [&](int id) {
    const Node* n = u.producer(id);
    return n != nullptr && (n->op == "MatMul" || n->op == "Mul" || n->op == "Div");
  };
  if (p != nullptr && p->op == "Add" && p->inputs.size() == 2) {
    const int i = is_scores(p->inputs[0]) ? 0 : (is_scores(p->inputs[1]) ? 1 : -1);
    if (i < 0) return false;
    x = p->inputs[static_cast<size_t>(i)];
    r->bias = p->inputs[static_cast<size_t>(1 - i)];
    if (u.sole_consumer(x) < 0) return false;
    p = u.producer(x);
  }
  if (p != nullptr && (p->op == "Mul" || p->op == "Div") && p->inputs.size() == 2) {
    const bool first = g.at(p->inputs[0]).is_constant();
    if (p->op == "Div" && first) return false;
    const float c = scalar(g, p->inputs[first ? 0 : 1]);
    r->scale = p->op == "Div" ? 1.0f / c : c;
    x = p->inputs[first ? 1 : 0];
    if (u.sole_consumer(x) < 0) return false;
    p = u.producer(x);
  }
  if (p == nullptr || p->op != "MatMul" || g.at(p->inputs[1]).is_constant()) return false;
  // Dot-product attention from here on: say why when it does not fuse.
  if (axis != -1 && axis != 2) throw NotMatched{"softmax is not over the last axis (the keys)"};
  r->q = p->inputs[0];
  r->kt = p->inputs[1];
  const Shape& qs = g.at(r->q).shape;
  const Shape& ks = g.at(r->kt).shape;
  if (qs.size() != 3 || ks.size() != 3 || qs[0] != ss[0] || ks[0] != ss[0]) {
    throw NotMatched{"q and keys are not [B, Q, Dk] and [B, Dk, E]"};
  }
  r->b = ss[0];
  r->queries = ss[1];
  r->keys = ss[2];
  r->key_dim = qs[2];
  if (r->keys > kernels::kSdpaMaxKeys) {
    throw NotMatched{fmt::format("more than {} keys", kernels::kSdpaMaxKeys)};
  }
  if (r->bias >= 0) {
    const Tensor& bt = g.at(r->bias);
    if (bt.dtype != DType::kFloat || bt.shape.size() != 3)
      throw NotMatched{"the mask is not float of rank 3"};
    int64_t stride = 1;
    for (size_t i = 3; i-- > 0;) {
      if (bt.shape[i] != 1 && bt.shape[i] != ss[i])
        throw NotMatched{"the mask does not broadcast to the scores"};
      r->bias_stride[i] = bt.shape[i] == 1 ? 0 : stride;
      stride *= bt.shape[i];
    }
  }
  const int next = u.sole_consumer(softmax.outputs[0]);
  const Node* mm = u.node(next);
  if (mm == nullptr || mm->op != "MatMul" || mm->inputs[0] != softmax.outputs[0]) {
    throw NotMatched{"the weights are not only multiplied by the values (MatMul)"};
  }
  r->v = mm->inputs[1];
  const Shape& vs = g.at(r->v).shape;
  if (vs.size() != 3 || vs[0] != r->b || vs[1] != r->keys)
    throw NotMatched{"values are not [B, E, Dv]"};
  r->value_dim = vs[2];
  r->value_node = static_cast<size_t>(next);
  return true;
}

}  // namespace

void fuse_dot_product_attention(Graph& g, PassStats* stats) {
  std::vector<Sdpa> found;
  {
    const GraphUses u(g);
    for (size_t i = 0; i < g.nodes.size(); ++i) {
      if (g.nodes[i].op != "Softmax") continue;
      Sdpa r;
      try {
        if (!match(g, u, i, &r)) continue;
        stats->attention.push_back(fmt::format(
            "{}: fused (dot-product: B {}, Q {}, E {}, Dk {}, Dv {}{})", g.nodes[i].name, r.b,
            r.queries, r.keys, r.key_dim, r.value_dim, r.bias >= 0 ? ", masked" : ""));
        found.push_back(r);
      } catch (const NotMatched& e) {
        stats->attention.push_back(fmt::format(
            "{}: not fused (dot-product attention), unfused ops kept: {}", g.nodes[i].name, e.why));
      }
    }
  }
  for (const Sdpa& r : found) {
    Node& n = g.nodes[r.value_node];
    Node f;
    f.name = n.name + "/sdpa";
    f.op = "I2xSdpa";
    f.outputs = {n.outputs[0]};
    f.inputs = {r.q, r.kt, r.v, r.bias};
    f.call.emit = [r](const std::vector<std::string>& in, const std::vector<std::string>& out) {
      return fmt::format(
          "i2x::kernels::sdpa_attention_f32<{}, {}>(\n    i2x::kernels::SdpaShape{{{}, {}, {}, "
          "{:a}f, {{{}, "
          "{}, {}}}}},\n    {}, {}, {}, {}, {});",
          r.key_dim, r.value_dim, r.b, r.queries, r.keys, static_cast<double>(r.scale),
          r.bias_stride[0], r.bias_stride[1], r.bias_stride[2], in[0], in[1], in[2],
          in[3].empty() ? "nullptr" : in[3], out[0]);
    };
    n = std::move(f);
    ++stats->fused;
  }
}

}  // namespace i2x::codegen
