#include "i2x/codegen/generate.h"

#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "i2x/codegen/onnx_import.h"

namespace i2x::codegen {

Generated generate(const std::string& onnx_path, const std::string& card_path,
                   const PassOptions& passes, const EmitOptions& emit,
                   const ImportOptions& import) {
  Generated m;
  m.graph = import_model(onnx_path, card_path, import);
  QuantFile q;
  if (!import.quant_params.empty()) {
    q = load_quant_params(import.quant_params, onnx_path, file_sha256(onnx_path));
    attach_weight_codes(m.graph, q);
  }
  m.stats = run_passes(m.graph, passes);
  if (!import.quant_params.empty()) {
    quantize_graph(m.graph, q, &m.quant);
    m.fixed_point = true;
  }
  m.plan = plan_memory(m.graph);
  m.code = emit_model(m.graph, m.plan, m.stats, emit);
  return m;
}

std::string report_json(const Generated& m) {
  nlohmann::json r;
  std::map<std::string, int> ops;
  int init_calls = 0;
  for (const Node& n : m.graph.nodes) {
    ++ops[n.op];
    init_calls += n.in_init ? 1 : 0;
  }
  int64_t weights = 0;
  for (const Tensor& t : m.graph.tensors) {
    if (t.is_constant()) weights += static_cast<int64_t>(t.data.size());
  }
  r["graph"] = m.graph.name;
  r["kernel_calls"] = m.graph.nodes.size();
  r["init_calls"] = init_calls;
  r["ops"] = ops;
  r["folded"] = m.stats.folded;
  r["fused"] = m.stats.fused;
  r["merged"] = m.stats.merged;
  r["dead_removed"] = m.stats.removed;
  r["arena_bytes"] = m.plan.arena_bytes;
  r["persistent_bytes"] = m.plan.persistent_bytes;
  r["scratch_bytes"] = m.plan.scratch_bytes;
  r["peak_live_bytes"] = m.plan.peak_live_bytes;
  r["buffers"] = m.plan.buffers.size();
  r["in_place"] = m.plan.in_place;
  r["constant_bytes_before_dce"] = weights;
  r["attention"] = m.stats.attention;
  r["attention_canonicalised"] = m.stats.canonicalised;
  r["weights_blob_bytes"] = m.code.blob.size();
  r["weights_blob_fnv1a"] = m.code.blob_hash;
  r["sizes"] = m.graph.sizes;
  if (m.fixed_point) {
    int64_t weight_bytes = 0;
    std::set<int> read;
    for (const Node& n : m.graph.nodes) {
      for (int id : n.inputs) {
        if (id >= 0 && m.graph.at(id).is_constant() && read.insert(id).second)
          weight_bytes += static_cast<int64_t>(m.graph.at(id).bytes());
      }
    }
    r["numeric"] = "fixed";
    r["weight_bytes"] = m.code.weight_bytes;
    r["fixed_point"] = {{"ops", m.quant.lines},
                        {"quantized_inputs", m.quant.quantized_inputs},
                        {"mask_inputs", m.quant.masks},
                        {"dequantized_outputs", m.quant.dequantized_outputs},
                        {"fused_activations", m.quant.fused_activations},
                        {"constant_bytes_read", weight_bytes}};
  }
  return r.dump(2);
}

}  // namespace i2x::codegen
