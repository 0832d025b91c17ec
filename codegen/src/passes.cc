#include "i2x/codegen/passes.h"

#include <fmt/format.h>

#include <algorithm>
#include <map>
#include <optional>
#include <set>

#include "i2x/codegen/ops.h"
#include "i2x/kernels/matmul.h"

namespace i2x::codegen {
namespace {

bool all_inputs_constant(const Graph& g, const Node& n) {
  return std::all_of(n.inputs.begin(), n.inputs.end(),
                     [&](int id) { return id < 0 || g.at(id).is_constant(); });
}

bool any_input_sized(const Graph& g, const Node& n) {
  return std::any_of(n.inputs.begin(), n.inputs.end(),
                     [&](int id) { return id >= 0 && g.at(id).sized; });
}

void fold(Graph& g, Node& n) {
  if (any_input_sized(g, n)) {
    for (int id : n.outputs) {
      if (id >= 0) g.at(id).sized = true;
    }
  }
  if (n.call.alias) {
    Tensor& out = g.at(n.outputs[0]);
    out.data = g.at(n.inputs[0]).data;
    out.kind = TensorKind::kConstant;
    return;
  }
  std::vector<const void*> in;
  for (int id : n.inputs) in.push_back(id < 0 ? nullptr : g.at(id).data.data());
  std::vector<void*> out;
  for (int id : n.outputs) {
    if (id < 0) {
      out.push_back(nullptr);
      continue;
    }
    Tensor& t = g.at(id);
    t.data.assign(std::max<size_t>(t.bytes(), 1), 0);
    out.push_back(t.data.data());
  }
  n.call.host(in, out);
  for (int id : n.outputs) {
    if (id < 0) continue;
    Tensor& t = g.at(id);
    t.data.resize(t.bytes());
    t.kind = TensorKind::kConstant;
  }
}

std::vector<int> consumer_counts(const Graph& g) {
  std::vector<int> count(g.tensors.size(), 0);
  for (const Node& n : g.nodes) {
    for (int id : n.inputs) {
      if (id >= 0) ++count[static_cast<size_t>(id)];
    }
  }
  for (int id : g.outputs) count[static_cast<size_t>(id)] += 1000;  // never fuse away an output
  return count;
}

int activation_of(const std::string& op) {
  if (op == "Relu") return static_cast<int>(kernels::Activation::kRelu);
  if (op == "LeakyRelu") return static_cast<int>(kernels::Activation::kLeakyRelu);
  if (op == "Sigmoid") return static_cast<int>(kernels::Activation::kSigmoid);
  if (op == "Tanh") return static_cast<int>(kernels::Activation::kTanh);
  return -1;
}

}  // namespace

void lower_and_fold(Graph& g, PassStats* stats) {
  std::vector<Node> kept;
  for (Node& n : g.nodes) {
    lower_node(g, n);
    const bool produced_constant =
        !n.outputs.empty() && n.outputs[0] >= 0 && g.at(n.outputs[0]).is_constant();
    if (produced_constant) {
      if (any_input_sized(g, n)) {
        for (int id : n.outputs) {
          if (id >= 0) g.at(id).sized = true;
        }
      }
      ++stats->folded;
      continue;
    }
    if (all_inputs_constant(g, n) && (n.call.host || n.call.alias)) {
      fold(g, n);
      ++stats->folded;
      continue;
    }
    if (!n.call.emit && !n.call.alias) {
      throw GenerationError(fmt::format(
          "node '{}' ({}): can only be evaluated at generation time, but an input is not constant",
          n.name, n.op));
    }
    kept.push_back(std::move(n));
  }
  g.nodes = std::move(kept);
}

void fuse_matmul_bias_activation(Graph& g, PassStats* stats) {
  const std::vector<int> consumers = consumer_counts(g);
  std::vector<int> producer(g.tensors.size(), -1);
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    for (int id : g.nodes[i].outputs) {
      if (id >= 0) producer[static_cast<size_t>(id)] = static_cast<int>(i);
    }
  }
  // The unique consumer node of tensor `id`, or -1.
  auto sole_consumer = [&](int id) -> int {
    if (consumers[static_cast<size_t>(id)] != 1) return -1;
    for (size_t i = 0; i < g.nodes.size(); ++i) {
      const auto& in = g.nodes[i].inputs;
      if (std::find(in.begin(), in.end(), id) != in.end()) return static_cast<int>(i);
    }
    return -1;
  };
  std::set<size_t> removed;
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    Node& n = g.nodes[i];
    if (removed.count(i) != 0) continue;
    if (n.op != "MatMul" && n.op != "Gemm") continue;
    int last = n.outputs[0];
    if (n.op == "MatMul") {
      const Tensor& y = g.at(last);
      if (y.shape.size() < 2) continue;
      const int add = sole_consumer(last);
      if (add < 0 || g.nodes[static_cast<size_t>(add)].op != "Add") continue;
      Node& add_node = g.nodes[static_cast<size_t>(add)];
      const int bias = add_node.inputs[0] == last ? add_node.inputs[1] : add_node.inputs[0];
      const Tensor& b = g.at(bias);
      // Only a bias along the output's last axis: any other broadcast changes shape.
      const int64_t cols = y.shape.back();
      if (b.elements() != cols || b.shape.empty() || b.shape.back() != cols ||
          b.shape.size() > y.shape.size() || b.dtype != DType::kFloat) {
        continue;
      }
      n.op = "I2xMatMul";
      n.inputs.push_back(bias);
      last = add_node.outputs[0];
      removed.insert(static_cast<size_t>(add));
      ++stats->fused;
    }
    const int act = sole_consumer(last);
    if (act >= 0 && activation_of(g.nodes[static_cast<size_t>(act)].op) >= 0 &&
        removed.count(static_cast<size_t>(act)) == 0) {
      Node& act_node = g.nodes[static_cast<size_t>(act)];
      if (n.op == "MatMul") n.op = "I2xMatMul";
      Attribute a;
      a.i = activation_of(act_node.op);
      n.attributes["activation"] = a;
      Attribute alpha;
      alpha.f = act_node.attr_f("alpha", 0.01f);
      n.attributes["activation_alpha"] = alpha;
      last = act_node.outputs[0];
      removed.insert(static_cast<size_t>(act));
      ++stats->fused;
    }
    if (last != n.outputs[0]) {
      n.outputs[0] = last;
      lower_node(g, n);
    }
  }
  std::vector<Node> kept;
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    if (removed.count(i) == 0) kept.push_back(std::move(g.nodes[i]));
  }
  g.nodes = std::move(kept);
}

void factor_shared_matmul(Graph& g, PassStats* stats) {
  const std::vector<int> consumers = consumer_counts(g);
  std::vector<int> producer(g.tensors.size(), -1);
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    for (int id : g.nodes[i].outputs) {
      if (id >= 0) producer[static_cast<size_t>(id)] = static_cast<int>(i);
    }
  }
  // t = A W, or t = c + A W with c a constant row: (matmul node, bias-add node or -1).
  struct Linear {
    int matmul = -1;
    int bias_add = -1;
    int bias = -1;
  };
  auto linear = [&](int t) -> std::optional<Linear> {
    if (consumers[static_cast<size_t>(t)] != 1) return std::nullopt;
    const int p = producer[static_cast<size_t>(t)];
    if (p < 0) return std::nullopt;
    const Node& n = g.nodes[static_cast<size_t>(p)];
    auto plain = [&](int node) {
      const Node& m = g.nodes[static_cast<size_t>(node)];
      return m.op == "MatMul" && g.at(m.inputs[1]).is_constant() &&
             g.at(m.inputs[1]).shape.size() == 2 && g.at(m.inputs[0]).dtype == DType::kFloat;
    };
    if (plain(p)) return Linear{p, -1, -1};
    if (n.op != "Add") return std::nullopt;
    for (int side = 0; side < 2; ++side) {
      const int c = n.inputs[static_cast<size_t>(side)];
      const int m = n.inputs[static_cast<size_t>(1 - side)];
      const int mp = producer[static_cast<size_t>(m)];
      if (g.at(c).is_constant() && g.at(c).shape.size() == 1 && mp >= 0 && plain(mp) &&
          consumers[static_cast<size_t>(m)] == 1 && g.at(c).elements() == g.at(m).shape.back()) {
        return Linear{mp, p, c};
      }
    }
    return std::nullopt;
  };
  std::set<size_t> removed;
  std::map<size_t, std::vector<Node>> replace;  // at the Add's place
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    const Node& n = g.nodes[i];
    if (n.op != "Add" || n.inputs.size() != 2 || removed.count(i) != 0) continue;
    auto x = linear(n.inputs[0]);
    auto y = linear(n.inputs[1]);
    if (!x || !y || (x->bias >= 0 && y->bias >= 0)) continue;
    if (x->bias < 0 && y->bias >= 0) std::swap(x, y);
    const Node& mx = g.nodes[static_cast<size_t>(x->matmul)];
    const Node& my = g.nodes[static_cast<size_t>(y->matmul)];
    const Tensor& a = g.at(mx.inputs[0]);
    const Tensor& b = g.at(my.inputs[0]);
    const Tensor& wx = g.at(mx.inputs[1]);
    const Tensor& wy = g.at(my.inputs[1]);
    // Equal weights, and equal calibrated codes (quant.gptq) where they have
    // them: the merged product rounds as both did.
    if (a.shape != b.shape || a.dtype != b.dtype || wx.shape != wy.shape || wx.data != wy.data ||
        wx.quant.codes != wy.quant.codes)
      continue;
    if (g.at(n.outputs[0]).shape != g.at(mx.outputs[0]).shape) continue;  // no broadcast
    for (int r : {x->matmul, y->matmul, x->bias_add}) {
      if (r >= 0 && removed.count(static_cast<size_t>(r)) != 0) goto next;
    }
    {
      // A W + B W (+ c) = (A + B) W (+ c): one product instead of two.
      Tensor sum;
      sum.name = g.at(n.outputs[0]).name + "/factored_sum";
      const int sum_id = g.add_tensor(std::move(sum));
      Node add;
      add.name = n.name + "/factored";
      add.op = "Add";
      add.inputs = {mx.inputs[0], my.inputs[0]};
      add.outputs = {sum_id};
      Node mm = g.nodes[static_cast<size_t>(x->matmul)];
      mm.inputs[0] = sum_id;
      std::vector<Node> seq;
      lower_node(g, add);
      seq.push_back(std::move(add));
      if (x->bias >= 0) {
        Node bias_add = g.nodes[static_cast<size_t>(x->bias_add)];
        Tensor product;
        product.name = g.at(n.outputs[0]).name + "/factored_product";
        const int product_id = g.add_tensor(std::move(product));
        mm.outputs = {product_id};
        lower_node(g, mm);
        bias_add.inputs = {x->bias, product_id};
        bias_add.outputs = {n.outputs[0]};
        lower_node(g, bias_add);
        seq.push_back(std::move(mm));
        seq.push_back(std::move(bias_add));
        removed.insert(static_cast<size_t>(x->bias_add));
      } else {
        mm.outputs = {n.outputs[0]};
        lower_node(g, mm);
        seq.push_back(std::move(mm));
      }
      removed.insert(static_cast<size_t>(x->matmul));
      removed.insert(static_cast<size_t>(y->matmul));
      removed.insert(i);
      replace[i] = std::move(seq);
      ++stats->fused;
    }
  next:;
  }
  std::vector<Node> kept;
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    auto it = replace.find(i);
    if (it != replace.end()) {
      for (Node& n : it->second) kept.push_back(std::move(n));
    } else if (removed.count(i) == 0) {
      kept.push_back(std::move(g.nodes[i]));
    }
  }
  g.nodes = std::move(kept);
}

namespace {

bool same_attribute(const Attribute& a, const Attribute& b) {
  const bool same_tensor =
      a.t.has_value() == b.t.has_value() &&
      (!a.t || (a.t->dtype == b.t->dtype && a.t->shape == b.t->shape && a.t->data == b.t->data));
  return a.i == b.i && a.f == b.f && a.s == b.s && a.ints == b.ints && a.floats == b.floats &&
         same_tensor;
}

bool same_computation(const Node& a, const Node& b) {
  if (a.op != b.op || a.inputs != b.inputs || a.outputs.size() != b.outputs.size() ||
      a.attributes.size() != b.attributes.size()) {
    return false;
  }
  for (const auto& [name, value] : a.attributes) {
    auto it = b.attributes.find(name);
    if (it == b.attributes.end() || !same_attribute(value, it->second)) return false;
  }
  return true;
}

}  // namespace

void eliminate_common_subexpressions(Graph& g, PassStats* stats) {
  std::vector<int> replacement(g.tensors.size(), -1);
  std::set<int> graph_outputs(g.outputs.begin(), g.outputs.end());
  std::map<std::pair<std::string, std::vector<int>>, std::vector<size_t>> seen;
  std::vector<bool> keep(g.nodes.size(), true);
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    Node& n = g.nodes[i];
    for (int& id : n.inputs) {
      if (id >= 0 && replacement[static_cast<size_t>(id)] >= 0) {
        id = replacement[static_cast<size_t>(id)];
      }
    }
    // A kernel that counts bad indices counts them once per call: keep every call.
    const bool mergeable = !n.call.counts_index_errors &&
                           std::none_of(n.outputs.begin(), n.outputs.end(), [&](int id) {
                             return id < 0 || graph_outputs.count(id) != 0;
                           });
    if (!mergeable) continue;
    std::vector<size_t>& same_key = seen[{n.op, n.inputs}];
    auto earlier = std::find_if(same_key.begin(), same_key.end(),
                                [&](size_t j) { return same_computation(g.nodes[j], n); });
    if (earlier == same_key.end()) {
      same_key.push_back(i);
      continue;
    }
    const Node& first = g.nodes[*earlier];
    for (size_t k = 0; k < n.outputs.size(); ++k) {
      replacement[static_cast<size_t>(n.outputs[k])] = first.outputs[k];
    }
    keep[i] = false;
    ++stats->merged;
  }
  std::vector<Node> kept;
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    if (keep[i]) kept.push_back(std::move(g.nodes[i]));
  }
  g.nodes = std::move(kept);
}

void eliminate_dead_nodes(Graph& g, PassStats* stats) {
  std::vector<bool> needed(g.tensors.size(), false);
  for (int id : g.outputs) needed[static_cast<size_t>(id)] = true;
  std::vector<bool> keep(g.nodes.size(), false);
  for (size_t i = g.nodes.size(); i-- > 0;) {
    const Node& n = g.nodes[i];
    for (int id : n.outputs) {
      if (id >= 0 && needed[static_cast<size_t>(id)]) keep[i] = true;
    }
    if (!keep[i]) continue;
    for (int id : n.inputs) {
      if (id >= 0) needed[static_cast<size_t>(id)] = true;
    }
  }
  std::vector<Node> kept;
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    if (keep[i]) {
      kept.push_back(std::move(g.nodes[i]));
    } else {
      ++stats->removed;
    }
  }
  g.nodes = std::move(kept);
}

void hoist_static(Graph& g, PassStats* stats) {
  std::vector<bool> is_static(g.tensors.size(), false);
  for (size_t i = 0; i < g.tensors.size(); ++i) {
    is_static[i] = g.tensors[i].kind == TensorKind::kStaticInput;
  }
  for (Node& n : g.nodes) {
    bool any_static = false;
    bool all_fixed = true;
    for (int id : n.inputs) {
      if (id < 0) continue;
      const bool s = is_static[static_cast<size_t>(id)];
      any_static = any_static || s;
      all_fixed = all_fixed && (s || g.at(id).is_constant());
    }
    n.in_init = any_static && all_fixed;
    if (!n.in_init) continue;
    ++stats->hoisted;
    for (int id : n.outputs) {
      if (id >= 0) is_static[static_cast<size_t>(id)] = true;
    }
  }
  schedule_init_first(g);
}

void schedule_init_first(Graph& g) {
  std::stable_partition(g.nodes.begin(), g.nodes.end(), [](const Node& n) { return n.in_init; });
}

PassStats run_passes(Graph& g, const PassOptions& options) {
  PassStats stats;
  lower_and_fold(g, &stats);
  gather_one_hot_matmul(g, &stats);
  move_constant_to_the_right(g, &stats);
  eliminate_dead_nodes(g, &stats);
  if (options.fuse) {
    factor_shared_matmul(g, &stats);
    eliminate_common_subexpressions(g, &stats);
  }
  if (options.fuse && options.fuse_attention) {
    canonicalize_gatv2_attention(g, &stats);
    fuse_dot_product_attention(g, &stats);
    eliminate_dead_nodes(g, &stats);  // the fused Softmaxes, before the GATv2 matcher sees them
    fuse_gatv2_attention(g, &stats);
    eliminate_dead_nodes(g, &stats);
  }
  if (options.fuse) fuse_matmul_bias_activation(g, &stats);
  hoist_static(g, &stats);
  for (size_t i = 0; i < g.outputs.size(); ++i) {
    const Tensor& t = g.at(g.outputs[i]);
    if (!t.shape_known) throw GenerationError("output '" + t.name + "' has no shape");
    if (i < g.output_card_shapes.size() && !g.output_card_shapes[i].empty() &&
        g.output_card_shapes[i] != t.shape) {
      throw GenerationError(
          fmt::format("output '{}': the graph computes shape {}, the model card says {}", t.name,
                      shape_string(t.shape), shape_string(g.output_card_shapes[i])));
    }
  }
  return stats;
}

}  // namespace i2x::codegen
