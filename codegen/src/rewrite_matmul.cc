// Two MatMul forms of the issue-16 model rewritten into ones both numeric
// paths have kernels for (passes.h): the per-agent mode sort's one-hot
// permutation product becomes a GatherElements (an exact copy, dtype-generic
// on the fixed-point path), and the smooth decoder's constant basis on the
// left becomes an ordinary weight on the right between two Transposes (the
// fixed-point path quantizes only a constant right operand).
#include <fmt/format.h>

#include <cstring>
#include <map>

#include "i2x/codegen/ops.h"
#include "i2x/codegen/passes.h"

namespace i2x::codegen {
namespace {

std::vector<int> producers(const Graph& g) {
  std::vector<int> p(g.tensors.size(), -1);
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    for (int id : g.nodes[i].outputs) {
      if (id >= 0) p[static_cast<size_t>(id)] = static_cast<int>(i);
    }
  }
  return p;
}

const Node* producer_of(const Graph& g, const std::vector<int>& p, int id, const char* op) {
  if (id < 0 || static_cast<size_t>(id) >= p.size() || p[static_cast<size_t>(id)] < 0)
    return nullptr;
  const Node& n = g.nodes[static_cast<size_t>(p[static_cast<size_t>(id)])];
  return n.op == op ? &n : nullptr;
}

int add_constant(Graph& g, const std::string& name, DType t, std::vector<int64_t> shape,
                 const void* data) {
  Tensor c;
  c.name = name;
  c.dtype = t;
  c.shape = std::move(shape);
  c.shape_known = true;
  c.kind = TensorKind::kConstant;
  c.data.resize(static_cast<size_t>(c.elements()) * dtype_size(t));
  std::memcpy(c.data.data(), data, c.data.size());
  return g.add_tensor(std::move(c));
}

int add_intermediate(Graph& g, const std::string& name) {
  Tensor t;
  t.name = name;
  return g.add_tensor(std::move(t));
}

// The index tensor U [..., K, 1] of P = Cast(Equal(U, arange(K))) [..., K, K]
// (each row of P one 1 where U's index is in range, else all 0), or -1.
int one_hot_index(const Graph& g, const std::vector<int>& p, int cast_out) {
  const Node* cast = producer_of(g, p, cast_out, "Cast");
  if (cast == nullptr || cast->attr_i("to", 0) != static_cast<int64_t>(DType::kFloat)) return -1;
  const Node* eq = producer_of(g, p, cast->inputs[0], "Equal");
  if (eq == nullptr || eq->inputs.size() != 2) return -1;
  const Tensor& u = g.at(eq->inputs[0]);
  const Tensor& k = g.at(eq->inputs[1]);
  if (u.is_constant() || !k.is_constant() || (u.dtype != DType::kInt64 && u.dtype != DType::kInt32))
    return -1;
  const std::vector<int64_t> values = k.ints();
  for (size_t i = 0; i < values.size(); ++i) {
    if (values[i] != static_cast<int64_t>(i)) return -1;
  }
  const Tensor& out = g.at(cast_out);
  const size_t r = out.shape.size();
  if (r < 2 || u.shape.size() != r || u.shape[r - 1] != 1 ||
      out.shape[r - 1] != static_cast<int64_t>(values.size()) || k.shape.empty() ||
      k.elements() != static_cast<int64_t>(values.size()) || k.shape.back() != k.elements())
    return -1;
  return eq->inputs[0];
}

}  // namespace

void gather_one_hot_matmul(Graph& g, PassStats* stats) {
  const std::vector<int> p = producers(g);
  // Matched before any node moves (producer_of reads g.nodes).
  std::vector<int> index(g.nodes.size(), -1);
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    const Node& n = g.nodes[i];
    if (n.op == "MatMul" && n.inputs.size() == 2) index[i] = one_hot_index(g, p, n.inputs[0]);
  }
  std::vector<Node> kept;
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    Node& n = g.nodes[i];
    const int u = index[i];
    const Tensor* x = u >= 0 ? &g.at(n.inputs[1]) : nullptr;
    const Tensor* o = u >= 0 ? &g.at(n.outputs[0]) : nullptr;
    // X [..., K, D] of P's rank and batch; out[..., i, d] = X[..., U[..., i], d].
    if (x == nullptr || x->shape.size() != o->shape.size() ||
        x->shape[x->shape.size() - 2] != g.at(n.inputs[0]).shape.back() || o->shape != x->shape ||
        x->dtype != DType::kFloat) {
      kept.push_back(std::move(n));
      continue;
    }
    const size_t r = x->shape.size();
    std::vector<int64_t> target(r, 1);
    target[r - 1] = x->shape[r - 1];  // [1, ..., 1, D]: no batch size in the constant (--dim)
    const std::string base = o->name;
    const int shape_id = add_constant(g, base + "/gather_shape", DType::kInt64,
                                      {static_cast<int64_t>(r)}, target.data());
    const int index_id = add_intermediate(g, base + "/gather_index");
    Node expand;
    expand.name = n.name + "/gather_index";
    expand.op = "Expand";
    expand.inputs = {u, shape_id};
    expand.outputs = {index_id};
    lower_node(g, expand);
    Node gather;
    gather.name = n.name + "/gather";
    gather.op = "GatherElements";
    gather.inputs = {n.inputs[1], index_id};
    gather.outputs = n.outputs;
    gather.attributes["axis"].i = static_cast<int64_t>(r) - 2;
    lower_node(g, gather);
    kept.push_back(std::move(expand));
    kept.push_back(std::move(gather));
    ++stats->fused;
  }
  g.nodes = std::move(kept);
}

void move_constant_to_the_right(Graph& g, PassStats* stats) {
  std::vector<Node> kept;
  for (Node& n : g.nodes) {
    const bool match =
        n.op == "MatMul" && n.inputs.size() == 2 && n.inputs[0] >= 0 &&
        g.at(n.inputs[0]).is_constant() && !g.at(n.inputs[1]).is_constant() &&
        g.at(n.inputs[0]).dtype == DType::kFloat && g.at(n.inputs[0]).shape.size() == 2 &&
        !g.at(n.inputs[0]).sized && g.at(n.inputs[1]).shape.size() >= 2 &&
        g.at(n.inputs[1]).shape[g.at(n.inputs[1]).shape.size() - 2] == g.at(n.inputs[0]).shape[1];
    if (!match) {
      kept.push_back(std::move(n));
      continue;
    }
    // C X = (X^T C^T)^T over the last two axes: C^T [m, T] is a weight.
    const Tensor& c = g.at(n.inputs[0]);
    const int64_t rows = c.shape[0], cols = c.shape[1];
    std::vector<float> ct(static_cast<size_t>(rows * cols));
    for (int64_t i = 0; i < rows; ++i) {
      for (int64_t j = 0; j < cols; ++j)
        ct[static_cast<size_t>(j * rows + i)] = c.as<float>()[i * cols + j];
    }
    const std::string base = g.at(n.outputs[0]).name;
    const int ct_id =
        add_constant(g, c.name + "/transposed", DType::kFloat, {cols, rows}, ct.data());
    const size_t r = g.at(n.inputs[1]).shape.size();
    std::vector<int64_t> perm(r);
    for (size_t i = 0; i < r; ++i) perm[i] = static_cast<int64_t>(i);
    std::swap(perm[r - 1], perm[r - 2]);
    Node xt;
    xt.name = n.name + "/lhs_t";
    xt.op = "Transpose";
    xt.inputs = {n.inputs[1]};
    xt.outputs = {add_intermediate(g, base + "/lhs_t")};
    xt.attributes["perm"].ints = perm;
    lower_node(g, xt);
    Node mm;
    mm.name = n.name + "/swapped";
    mm.op = "MatMul";
    mm.inputs = {xt.outputs[0], ct_id};
    // Named after the product it transposes: the fixed-point path takes its parameters.
    mm.outputs = {add_intermediate(g, base + "/swapped")};
    lower_node(g, mm);
    Node back;
    back.name = n.name + "/swapped_back";
    back.op = "Transpose";
    back.inputs = mm.outputs;
    back.outputs = n.outputs;
    back.attributes["perm"].ints = perm;
    lower_node(g, back);
    kept.push_back(std::move(xt));
    kept.push_back(std::move(mm));
    kept.push_back(std::move(back));
    ++stats->fused;
  }
  g.nodes = std::move(kept);
}

}  // namespace i2x::codegen
