#include "i2x/codegen/ir.h"

#include <fmt/format.h>

namespace i2x::codegen {

bool is_supported(DType t) {
  switch (t) {
    case DType::kFloat:
    case DType::kDouble:
    case DType::kUint8:
    case DType::kInt8:
    case DType::kUint16:
    case DType::kInt16:
    case DType::kInt32:
    case DType::kInt64:
    case DType::kUint32:
    case DType::kUint64:
    case DType::kBool:
      return true;
    default:
      return false;
  }
}

size_t dtype_size(DType t) {
  return dispatch(t, [](auto v) { return sizeof(v); });
}

std::string dtype_name(DType t) {
  switch (t) {
    case DType::kFloat:
      return "float";
    case DType::kDouble:
      return "double";
    case DType::kUint8:
      return "uint8";
    case DType::kInt8:
      return "int8";
    case DType::kUint16:
      return "uint16";
    case DType::kInt16:
      return "int16";
    case DType::kInt32:
      return "int32";
    case DType::kInt64:
      return "int64";
    case DType::kUint32:
      return "uint32";
    case DType::kUint64:
      return "uint64";
    case DType::kBool:
      return "bool";
    default:
      return fmt::format("dtype{}", static_cast<int>(t));
  }
}

std::string dtype_cpp_type(DType t) {
  switch (t) {
    case DType::kFloat:
    case DType::kDouble:
    case DType::kBool:
      return dtype_name(t);
    default:
      return "std::" + dtype_name(t) + "_t";
  }
}

int64_t Tensor::elements() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::vector<int64_t> Tensor::ints() const {
  std::vector<int64_t> out(static_cast<size_t>(elements()));
  dispatch(dtype, [&](auto v) {
    using T = decltype(v);
    for (size_t i = 0; i < out.size(); ++i) out[i] = static_cast<int64_t>(as<T>()[i]);
  });
  return out;
}

std::vector<double> Tensor::reals() const {
  std::vector<double> out(static_cast<size_t>(elements()));
  dispatch(dtype, [&](auto v) {
    using T = decltype(v);
    for (size_t i = 0; i < out.size(); ++i) out[i] = static_cast<double>(as<T>()[i]);
  });
  return out;
}

int64_t Node::attr_i(const std::string& a, int64_t fallback) const {
  auto it = attributes.find(a);
  return it == attributes.end() ? fallback : it->second.i;
}

float Node::attr_f(const std::string& a, float fallback) const {
  auto it = attributes.find(a);
  return it == attributes.end() ? fallback : it->second.f;
}

std::vector<int64_t> Node::attr_ints(const std::string& a, std::vector<int64_t> fallback) const {
  auto it = attributes.find(a);
  return it == attributes.end() ? fallback : it->second.ints;
}

std::string Node::attr_s(const std::string& a, const std::string& fallback) const {
  auto it = attributes.find(a);
  return it == attributes.end() ? fallback : it->second.s;
}

int Graph::add_tensor(Tensor t) {
  const int id = static_cast<int>(tensors.size());
  if (!t.name.empty()) by_name[t.name] = id;
  tensors.push_back(std::move(t));
  return id;
}

int Graph::find(const std::string& n) const {
  auto it = by_name.find(n);
  return it == by_name.end() ? -1 : it->second;
}

std::string shape_string(const std::vector<int64_t>& shape) {
  return fmt::format("[{}]", fmt::join(shape, ", "));
}

GraphUses::GraphUses(const Graph& g)
    : g_(g), producer_(g.tensors.size(), -1), readers_(g.tensors.size()) {
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    for (int id : g.nodes[i].outputs) {
      if (id >= 0) producer_[static_cast<size_t>(id)] = static_cast<int>(i);
    }
    for (int id : g.nodes[i].inputs) {
      if (id >= 0) readers_[static_cast<size_t>(id)].push_back(static_cast<int>(i));
    }
  }
  for (int id : g.outputs) readers_[static_cast<size_t>(id)].push_back(-1);
}

const Node* GraphUses::producer(int id) const { return node(producer_index(id)); }

int GraphUses::sole_consumer(int id) const {
  const std::vector<int>& r = readers_[static_cast<size_t>(id)];
  return r.size() == 1 ? r[0] : -1;
}

const Node* GraphUses::node(int index) const {
  return index < 0 ? nullptr : &g_.nodes[static_cast<size_t>(index)];
}

}  // namespace i2x::codegen
