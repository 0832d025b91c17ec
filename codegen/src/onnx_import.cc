#include "i2x/codegen/onnx_import.h"

#include <fmt/format.h>
#include <onnx/onnx_pb.h>
#include <openssl/evp.h>

#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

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

std::string sha256_hex(const std::string& bytes) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), md, &len, EVP_sha256(), nullptr) != 1) {
    throw GenerationError("SHA-256 failed");
  }
  std::string hex;
  for (unsigned int i = 0; i < len; ++i) hex += fmt::format("{:02x}", md[i]);
  return hex;
}

const char* card_dtype(int onnx_type) {
  switch (onnx_type) {
    case onnx::TensorProto::FLOAT:
      return "float32";
    case onnx::TensorProto::INT64:
      return "int64";
    case onnx::TensorProto::INT32:
      return "int32";
    case onnx::TensorProto::DOUBLE:
      return "float64";
    case onnx::TensorProto::BOOL:
      return "bool";
    case onnx::TensorProto::UINT8:
      return "uint8";
    case onnx::TensorProto::INT8:
      return "int8";
    default:
      return "?";
  }
}

// The card must describe this very ONNX file: its hash, and every graph input
// and output by name, dtype and (where the file fixes it) shape.
void check_card(const onnx::ModelProto& model, const std::string& bytes,
                const std::string& onnx_path, const std::string& card_path) {
  std::ifstream in(card_path);
  nlohmann::json card;
  try {
    card = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw GenerationError(fmt::format("model card {}: {}", card_path, e.what()));
  }
  const std::string where = fmt::format("model card {} does not match {}", card_path, onnx_path);
  if (card.contains("onnx_sha256")) {
    const std::string want = card.at("onnx_sha256").get<std::string>();
    const std::string got = sha256_hex(bytes);
    if (want != got) {
      throw GenerationError(
          fmt::format("{}: onnx_sha256 is {}, the file's is {}", where, want, got));
    }
  }
  std::set<std::string> initializers;
  for (const auto& i : model.graph().initializer()) initializers.insert(i.name());
  for (const char* section : {"inputs", "outputs"}) {
    if (!card.contains(section)) continue;
    const bool inputs = std::string(section) == "inputs";
    std::map<std::string, const onnx::ValueInfoProto*> graph_values;
    for (const auto& v : inputs ? model.graph().input() : model.graph().output()) {
      if (initializers.count(v.name()) == 0) graph_values[v.name()] = &v;
    }
    std::set<std::string> named;
    for (const auto& entry : card.at(section)) {
      const std::string name = entry.value("name", "");
      named.insert(name);
      auto it = graph_values.find(name);
      if (it == graph_values.end()) {
        throw GenerationError(
            fmt::format("{}: the card's {} '{}' is not a graph {}", where, section, name, section));
      }
      const auto& type = it->second->type().tensor_type();
      if (entry.contains("dtype") &&
          entry.at("dtype").get<std::string>() != card_dtype(type.elem_type())) {
        throw GenerationError(fmt::format("{}: {} '{}' is {} in the card, {} in the graph", where,
                                          section, name, entry.at("dtype").get<std::string>(),
                                          card_dtype(type.elem_type())));
      }
      if (entry.contains("shape") && type.has_shape()) {
        const auto want = entry.at("shape").get<std::vector<int64_t>>();
        std::vector<int64_t> got;
        bool fixed = true;
        for (const auto& d : type.shape().dim()) {
          fixed = fixed && d.has_dim_value();
          got.push_back(d.has_dim_value() ? d.dim_value() : -1);
        }
        if (got.size() != want.size() || (fixed && got != want)) {
          throw GenerationError(fmt::format("{}: {} '{}' has shape {} in the card, {} in the graph",
                                            where, section, name, shape_string(want),
                                            shape_string(got)));
        }
      }
    }
    for (const auto& [name, v] : graph_values) {
      if (named.count(name) == 0) {
        throw GenerationError(
            fmt::format("{}: graph {} '{}' is missing from the card", where, section, name));
      }
    }
  }
}

// Re-sizes one card size (e.g. N_max) throughout the model, before import.
// Returns the names of the constants it rewrote.
std::set<std::string> resize_dim(onnx::ModelProto& model, std::map<std::string, CardTensor>& card,
                                 const Graph& g, const std::string& size, int64_t value) {
  auto it = g.sizes.find(size);
  if (it == g.sizes.end()) {
    throw GenerationError(fmt::format("--dim {}: the model card has no size '{}'", size, size));
  }
  const int64_t old = it->second;
  if (value <= 0) throw GenerationError(fmt::format("--dim {}={}: must be positive", size, value));
  for (const auto& [other, v] : g.sizes) {
    if (other != size && v == old) {
      throw GenerationError(fmt::format(
          "--dim {}: sizes '{}' and '{}' are both {}; a dimension of {} cannot be told apart", size,
          size, other, old, old));
    }
  }
  const std::string why = fmt::format("--dim {}={} (card value {})", size, value, old);
  auto resize_shape = [&](std::vector<int64_t>& shape, const std::string& what, bool leading_ok) {
    for (size_t i = 0; i < shape.size(); ++i) {
      if (shape[i] != old) continue;
      if (i != 0 || !leading_ok) {
        throw GenerationError(
            fmt::format("{}: {} has {} in dimension {} of {}; only the leading "
                        "dimension of per-cycle tensors can be re-sized",
                        why, what, old, i, shape_string(shape)));
      }
      shape[i] = value;
    }
  };
  for (auto& [name, t] : card) {
    if (t.has_shape) resize_shape(t.shape, "'" + name + "'", !t.is_static);
  }
  auto resize_value_info = [&](onnx::ValueInfoProto& v) {
    auto* shape = v.mutable_type()->mutable_tensor_type()->mutable_shape();
    for (int i = 0; i < shape->dim_size(); ++i) {
      if (shape->dim(i).has_dim_value() && shape->dim(i).dim_value() == old && i == 0) {
        shape->mutable_dim(i)->set_dim_value(value);
      }
    }
  };
  auto* graph = model.mutable_graph();
  for (auto& v : *graph->mutable_input()) resize_value_info(v);
  for (auto& v : *graph->mutable_output()) resize_value_info(v);
  graph->clear_value_info();  // intermediate shapes went stale; they are inferred again

  // Who reads each value, to tell a Reshape target from anything else.
  std::map<std::string, std::vector<std::pair<const onnx::NodeProto*, int>>> readers;
  for (const auto& n : graph->node()) {
    for (int i = 0; i < n.input_size(); ++i) readers[n.input(i)].emplace_back(&n, i);
  }
  std::set<std::string> rewritten;
  auto rewrite = [&](onnx::TensorProto& p, const std::string& name) {
    Tensor t = tensor_from_proto(p, "constant '" + name + "'");
    const bool in_shape = std::find(t.shape.begin(), t.shape.end(), old) != t.shape.end();
    const bool integer = t.dtype == DType::kInt64 || t.dtype == DType::kInt32;
    bool in_values = false;
    if (integer && t.shape.size() <= 1) {
      for (int64_t v : t.ints()) in_values = in_values || v == old;
    }
    if (!in_shape && !in_values) return;
    std::vector<uint8_t> data;
    if (in_shape) {
      const size_t element = dtype_size(t.dtype);
      bool uniform = t.shape[0] == old && t.data.size() >= element;
      for (size_t i = element; uniform && i < t.data.size(); i += element) {
        uniform = std::memcmp(t.data.data(), t.data.data() + i, element) == 0;
      }
      if (!uniform) {
        throw GenerationError(fmt::format(
            "{}: constant '{}' of shape {} is sized by {} (= {}) and is not one value repeated "
            "along its leading dimension: export the model at that size instead",
            why, name, shape_string(t.shape), size, old));
      }
      std::vector<int64_t> shape = t.shape;
      resize_shape(shape, "constant '" + name + "'", true);
      int64_t count = 1;
      for (int64_t d : shape) count *= d;
      for (int64_t i = 0; i < count; ++i)
        data.insert(data.end(), t.data.begin(), t.data.begin() + element);
      p.clear_dims();
      for (int64_t d : shape) p.add_dims(d);
    } else {
      // A shape baked into the graph: only Reshape targets with the size leading.
      for (const auto& [node, slot] : readers[name]) {
        if (node->op_type() != "Reshape" || slot != 1) {
          throw GenerationError(fmt::format(
              "{}: constant '{}' holds {} and feeds input {} of {} '{}', not a Reshape target", why,
              name, old, slot, node->op_type(), node->name()));
        }
      }
      std::vector<int64_t> v = t.ints();
      for (size_t i = 0; i < v.size(); ++i) {
        if (v[i] == old && i != 0) {
          throw GenerationError(
              fmt::format("{}: Reshape target '{}' = {} holds {} past its leading dimension", why,
                          name, shape_string(v), old));
        }
      }
      v[0] = value;
      data.resize(t.data.size());
      for (size_t i = 0; i < v.size(); ++i) {
        if (t.dtype == DType::kInt64) {
          std::memcpy(data.data() + i * 8, &v[i], 8);
        } else {
          const int32_t x = static_cast<int32_t>(v[i]);
          std::memcpy(data.data() + i * 4, &x, 4);
        }
      }
    }
    p.clear_float_data();
    p.clear_int32_data();
    p.clear_int64_data();
    p.clear_double_data();
    p.clear_uint64_data();
    p.set_raw_data(std::string(data.begin(), data.end()));
    rewritten.insert(name);
  };
  for (auto& init : *graph->mutable_initializer()) rewrite(init, init.name());
  for (auto& n : *graph->mutable_node()) {
    if (n.op_type() != "Constant") continue;
    for (auto& a : *n.mutable_attribute()) {
      if (a.name() == "value" && a.has_t()) rewrite(*a.mutable_t(), n.output(0));
    }
  }
  return rewritten;
}

}  // namespace

Graph import_model(const std::string& onnx_path, const std::string& card_path,
                   const ImportOptions& options) {
  onnx::ModelProto model;
  {
    std::ifstream in(onnx_path, std::ios::binary);
    std::stringstream bytes;
    bytes << in.rdbuf();
    if (!in || !model.ParseFromString(bytes.str())) {
      throw GenerationError("cannot read ONNX model " + onnx_path);
    }
    if (!card_path.empty()) check_card(model, bytes.str(), onnx_path, card_path);
  }
  Graph g;
  for (const auto& opset : model.opset_import()) {
    if (opset.domain().empty() || opset.domain() == "ai.onnx") {
      g.opset = static_cast<int>(opset.version());
    }
  }
  auto card = read_card(card_path, &g);
  std::set<std::string> sized;
  for (const auto& [size, value] : options.dims) {
    if (card_path.empty()) throw GenerationError("--dim needs a model card");
    const auto names = resize_dim(model, card, g, size, value);
    sized.insert(names.begin(), names.end());
    g.sizes[size] = value;
  }
  if (!options.write_onnx.empty()) {
    std::ofstream out(options.write_onnx, std::ios::binary);
    if (!out || !model.SerializeToOstream(&out)) {
      throw GenerationError("cannot write " + options.write_onnx);
    }
  }
  const auto& graph = model.graph();
  g.name = graph.name();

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
    g.output_card_shapes.push_back(
        it != card.end() && it->second.has_shape ? it->second.shape : std::vector<int64_t>{});
    g.outputs.push_back(id);
  }
  for (const std::string& name : sized) {
    const int id = g.find(name);
    if (id >= 0) g.at(id).sized = true;
  }
  return g;
}

}  // namespace i2x::codegen

namespace i2x::codegen {

std::string file_sha256(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw GenerationError("cannot read " + path);
  std::stringstream bytes;
  bytes << in.rdbuf();
  return sha256_hex(bytes.str());
}

}  // namespace i2x::codegen
