#include "i2x/codegen/onnx_import.h"

#include <fmt/format.h>
#include <onnx/onnx_pb.h>

#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

namespace i2x::codegen {
namespace {

template <class To, class From>
void copy_typed(const google::protobuf::RepeatedField<From>& field, std::vector<uint8_t>* out) {
  out->resize(static_cast<size_t>(field.size()) * sizeof(To));
  for (int i = 0; i < field.size(); ++i) {
    const To v = static_cast<To>(field.Get(i));
    std::memcpy(out->data() + static_cast<size_t>(i) * sizeof(To), &v, sizeof(To));
  }
}

Tensor tensor_from_proto(const onnx::TensorProto& p, const std::string& where) {
  Tensor t;
  t.name = p.name();
  t.dtype = static_cast<DType>(p.data_type());
  t.kind = TensorKind::kConstant;
  t.shape_known = true;
  for (int64_t d : p.dims()) t.shape.push_back(d);
  if (!is_supported(t.dtype)) {
    throw GenerationError(
        fmt::format("{}: tensor '{}' has unsupported dtype {}", where, t.name, p.data_type()));
  }
  if (p.data_location() == onnx::TensorProto::EXTERNAL) {
    throw GenerationError(fmt::format("{}: tensor '{}' uses external data", where, t.name));
  }
  if (p.has_raw_data()) {
    t.data.assign(p.raw_data().begin(), p.raw_data().end());
  } else {
    dispatch(t.dtype, [&](auto v) {
      using T = decltype(v);
      switch (t.dtype) {
        case DType::kFloat:
          copy_typed<T>(p.float_data(), &t.data);
          break;
        case DType::kDouble:
          copy_typed<T>(p.double_data(), &t.data);
          break;
        case DType::kInt64:
          copy_typed<T>(p.int64_data(), &t.data);
          break;
        case DType::kUint32:
        case DType::kUint64:
          copy_typed<T>(p.uint64_data(), &t.data);
          break;
        default:
          copy_typed<T>(p.int32_data(), &t.data);
      }
    });
  }
  if (t.data.size() != t.bytes()) {
    throw GenerationError(fmt::format("{}: tensor '{}' holds {} bytes, shape {} needs {}", where,
                                      t.name, t.data.size(), shape_string(t.shape), t.bytes()));
  }
  return t;
}

Attribute attribute_from_proto(const onnx::AttributeProto& a, const std::string& where) {
  Attribute out;
  out.i = a.i();
  out.f = a.f();
  out.s = a.s();
  out.ints.assign(a.ints().begin(), a.ints().end());
  out.floats.assign(a.floats().begin(), a.floats().end());
  if (a.has_t()) out.t = tensor_from_proto(a.t(), where);
  if (a.type() == onnx::AttributeProto::GRAPH || a.type() == onnx::AttributeProto::GRAPHS) {
    throw GenerationError(fmt::format("{}: attribute '{}' holds a subgraph", where, a.name()));
  }
  return out;
}

struct CardTensor {
  std::vector<int64_t> shape;
  bool has_shape = false;
  bool is_static = false;
  std::string meaning;
};

std::map<std::string, CardTensor> read_card(const std::string& path, Graph* g) {
  std::map<std::string, CardTensor> out;
  if (path.empty()) return out;
  std::ifstream in(path);
  if (!in) throw GenerationError("cannot open model card " + path);
  nlohmann::json card;
  try {
    card = nlohmann::json::parse(in);
    for (const char* section : {"inputs", "outputs"}) {
      if (!card.contains(section)) continue;
      for (const auto& entry : card.at(section)) {
        CardTensor t;
        if (entry.contains("shape")) {
          t.shape = entry.at("shape").get<std::vector<int64_t>>();
          t.has_shape = true;
        }
        t.is_static = entry.value("static", false);
        t.meaning = entry.value("meaning", "");
        out[entry.at("name").get<std::string>()] = t;
      }
    }
    if (card.contains("sizes")) {
      for (const auto& [name, value] : card.at("sizes").items()) {
        if (value.is_number_integer()) g->sizes[name] = value.get<int64_t>();
      }
    }
  } catch (const nlohmann::json::exception& e) {
    throw GenerationError(fmt::format("model card {}: {}", path, e.what()));
  }
  return out;
}

void apply_value_info(const onnx::ValueInfoProto& info, const CardTensor* card, Tensor* t) {
  if (!info.type().has_tensor_type()) {
    throw GenerationError(fmt::format("graph value '{}' is not a tensor", info.name()));
  }
  const auto& type = info.type().tensor_type();
  t->dtype = static_cast<DType>(type.elem_type());
  if (!is_supported(t->dtype)) {
    throw GenerationError(
        fmt::format("graph value '{}' has unsupported dtype {}", info.name(), type.elem_type()));
  }
  if (card != nullptr && card->has_shape) {
    t->shape = card->shape;
    t->shape_known = true;
    return;
  }
  if (!type.has_shape()) return;
  t->shape.clear();
  for (const auto& d : type.shape().dim()) {
    if (!d.has_dim_value()) {
      throw GenerationError(fmt::format(
          "graph value '{}' has dynamic dimension '{}': give its shape in the model card",
          info.name(), d.dim_param()));
    }
    t->shape.push_back(d.dim_value());
  }
  t->shape_known = true;
}

}  // namespace

Graph import_model(const std::string& onnx_path, const std::string& card_path) {
  onnx::ModelProto model;
  {
    std::ifstream in(onnx_path, std::ios::binary);
    if (!in || !model.ParseFromIstream(&in)) {
      throw GenerationError("cannot read ONNX model " + onnx_path);
    }
  }
  Graph g;
  for (const auto& opset : model.opset_import()) {
    if (opset.domain().empty() || opset.domain() == "ai.onnx") {
      g.opset = static_cast<int>(opset.version());
    }
  }
  const auto& graph = model.graph();
  g.name = graph.name();
  const auto card = read_card(card_path, &g);

  for (const auto& init : graph.initializer()) {
    g.add_tensor(tensor_from_proto(init, "initializer"));
  }
  for (const auto& in : graph.input()) {
    if (g.find(in.name()) >= 0) continue;  // an initializer listed as input: a constant
    Tensor t;
    t.name = in.name();
    auto it = card.find(in.name());
    const CardTensor* c = it == card.end() ? nullptr : &it->second;
    apply_value_info(in, c, &t);
    if (!t.shape_known) {
      throw GenerationError(fmt::format("input '{}' has no shape", in.name()));
    }
    t.kind = (c != nullptr && c->is_static) ? TensorKind::kStaticInput : TensorKind::kInput;
    if (c != nullptr) t.meaning = c->meaning;
    g.inputs.push_back(g.add_tensor(std::move(t)));
  }
  for (const auto& node : graph.node()) {
    Node n;
    n.name =
        node.name().empty() ? fmt::format("{}_{}", node.op_type(), g.nodes.size()) : node.name();
    n.op = node.op_type();
    if (!node.domain().empty() && node.domain() != "ai.onnx") {
      throw GenerationError(
          fmt::format("node '{}': operator domain '{}' is not supported", n.name, node.domain()));
    }
    for (const auto& a : node.attribute()) {
      n.attributes[a.name()] = attribute_from_proto(a, "node '" + n.name + "'");
    }
    for (const auto& in : node.input()) {
      if (in.empty()) {
        n.inputs.push_back(-1);
        continue;
      }
      const int id = g.find(in);
      if (id < 0) {
        throw GenerationError(
            fmt::format("node '{}': input '{}' is not defined before it", n.name, in));
      }
      n.inputs.push_back(id);
    }
    for (const auto& out : node.output()) {
      if (out.empty()) {
        n.outputs.push_back(-1);
        continue;
      }
      Tensor t;
      t.name = out;
      n.outputs.push_back(g.add_tensor(std::move(t)));
    }
    g.nodes.push_back(std::move(n));
  }
  for (const auto& out : graph.output()) {
    const int id = g.find(out.name());
    if (id < 0)
      throw GenerationError(fmt::format("graph output '{}' is never produced", out.name()));
    auto it = card.find(out.name());
    if (it != card.end()) g.at(id).meaning = it->second.meaning;
    g.outputs.push_back(id);
  }
  return g;
}

}  // namespace i2x::codegen
