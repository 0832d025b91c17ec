// The operator table: every family's records, and lowering through them.
// A new family adds its function to common.h and to the list below.
#include <fmt/format.h>

#include <algorithm>

#include "common.h"

namespace i2x::codegen {

bool RuntimeInputs::reads(size_t input) const {
  return all || std::find(indices.begin(), indices.end(), input) != indices.end();
}

RuntimeInputs reads_all_inputs() { return {.all = true}; }

RuntimeInputs reads_inputs(std::initializer_list<size_t> indices) {
  return {.all = false, .indices = indices};
}

std::string numeric_path_name(NumericPath p) {
  switch (p) {
    case NumericPath::kFloat:
      return "float";
    case NumericPath::kInt8:
      return "int8";
    case NumericPath::kInt16:
      return "int16";
  }
  return "?";
}

Lowering OpRecord::lowering_for(NumericPath p) const {
  for (const auto& [path, lower] : lowerings) {
    if (path == p) return lower;
  }
  return nullptr;
}

const std::vector<OpRecord>& op_records() {
  static const std::vector<OpRecord> records = [] {
    std::vector<OpRecord> all;
    for (auto family : {ops::elementwise_ops, ops::matmul_ops, ops::normalization_ops,
                        ops::reduce_ops, ops::indexing_ops, ops::movement_ops, ops::view_ops,
                        ops::shape_ops, ops::attention_ops, ops::quantized_ops}) {
      for (OpRecord& r : family()) all.push_back(std::move(r));
    }
    // The fixed-point path's lowerings (quantized.cc) beside the float ones.
    for (OpRecord& r : all) {
      Lowering fixed = nullptr;
      if (auto it = ops::fixed_point_lowerings().find(r.name);
          it != ops::fixed_point_lowerings().end()) {
        fixed = it->second;
      } else if (ops::dtype_generic_ops().count(r.name) != 0) {
        fixed = r.lowering_for(NumericPath::kFloat);
      }
      if (fixed != nullptr && r.lowering_for(NumericPath::kInt8) == nullptr) {
        r.lowerings.push_back({NumericPath::kInt8, fixed});
        r.lowerings.push_back({NumericPath::kInt16, fixed});
      }
    }
    std::sort(all.begin(), all.end(),
              [](const OpRecord& a, const OpRecord& b) { return a.name < b.name; });
    return all;
  }();
  return records;
}

const OpRecord* find_op(const std::string& op) {
  const auto& records = op_records();
  auto it =
      std::lower_bound(records.begin(), records.end(), op,
                       [](const OpRecord& r, const std::string& name) { return r.name < name; });
  return it != records.end() && it->name == op ? &*it : nullptr;
}

const std::vector<std::string>& supported_ops() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const OpRecord& r : op_records()) {
      if (r.listing != OpListing::kInternal) v.push_back(r.name);
    }
    return v;
  }();
  return names;
}

NumericPath numeric_path(const Graph& g, const Node& node) {
  NumericPath path = NumericPath::kFloat;
  for (const auto* ids : {&node.inputs, &node.outputs}) {
    for (int id : *ids) {
      if (id < 0 || g.at(id).quant.scale.empty()) continue;
      path = g.at(id).dtype == DType::kInt16 ? NumericPath::kInt16 : NumericPath::kInt8;
    }
  }
  return path;
}

void lower_node(Graph& g, Node& n) {
  const OpRecord* record = find_op(n.op);
  if (record == nullptr) ops::fail(n, "operator is not supported");
  for (const auto& [name, value] : n.attributes) {
    if (record->attributes.count(name) == 0)
      ops::fail(n, "attribute '" + name + "' is not supported");
  }
  for (int id : n.inputs) {
    if (id >= 0 && !g.at(id).shape_known)
      ops::fail(n, "input '" + g.at(id).name + "' has no known shape");
  }
  if (record->lowerings.empty()) ops::fail(n, "is made by a pass and not lowered from ONNX");
  const NumericPath path = numeric_path(g, n);
  const Lowering lower = record->lowering_for(path);
  if (lower == nullptr) ops::fail(n, "has no " + numeric_path_name(path) + " lowering yet");
  n.call = KernelCall{};
  lower(g, n);
}

}  // namespace i2x::codegen
