// The generator's graph IR: tensors with dtype, static shape, optional
// constant data and (for the fixed-point path, empty on the float path)
// quantization parameters; nodes in schedule order.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

namespace i2x::codegen {

// Values match onnx::TensorProto::DataType.
enum class DType : int {
  kUndefined = 0,
  kFloat = 1,
  kUint8 = 2,
  kInt8 = 3,
  kUint16 = 4,
  kInt16 = 5,
  kInt32 = 6,
  kInt64 = 7,
  kBool = 9,
  kDouble = 11,
  kUint32 = 12,
  kUint64 = 13,
};

bool is_supported(DType t);
size_t dtype_size(DType t);
std::string dtype_name(DType t);      // "float"
std::string dtype_cpp_type(DType t);  // "float", "std::int64_t", ...

// Calls fn(T{}) with the C++ type of `t`; throws on an unsupported dtype.
template <class Fn>
decltype(auto) dispatch(DType t, Fn&& fn) {
  switch (t) {
    case DType::kFloat:
      return fn(float{});
    case DType::kDouble:
      return fn(double{});
    case DType::kUint8:
      return fn(uint8_t{});
    case DType::kInt8:
      return fn(int8_t{});
    case DType::kUint16:
      return fn(uint16_t{});
    case DType::kInt16:
      return fn(int16_t{});
    case DType::kInt32:
      return fn(int32_t{});
    case DType::kInt64:
      return fn(int64_t{});
    case DType::kUint32:
      return fn(uint32_t{});
    case DType::kUint64:
      return fn(uint64_t{});
    case DType::kBool:
      return fn(bool{});
    default:
      throw std::runtime_error("unsupported dtype " + std::to_string(static_cast<int>(t)));
  }
}

struct QuantParams {
  std::vector<float> scale;
  std::vector<int32_t> zero_point;
  int axis = -1;
  // The fixed-point path's storage type of the tensor (int8 / int16
  // activations, uint8 0/1 masks, int32 counts and sums): set by
  // quantize_graph() before the node that makes it is lowered.
  DType storage = DType::kUndefined;
  // A float weight's int8 codes from the calibration (quant.gptq's rounding),
  // in the constant's own row-major layout, at the per-output-channel scales
  // `code_scales`: the int8 weight takes them instead of rounding to nearest.
  // (Not `scale`: a scale marks a tensor of the integer path.)
  std::vector<int8_t> codes;
  std::vector<float> code_scales;
};

enum class TensorKind {
  kInput,        // given to run() every cycle
  kStaticInput,  // given once to init()
  kConstant,     // weights and folded values
  kIntermediate,
};

struct Tensor {
  std::string name;
  DType dtype = DType::kUndefined;
  std::vector<int64_t> shape;
  bool shape_known = false;
  TensorKind kind = TensorKind::kIntermediate;
  std::vector<uint8_t> data;  // kConstant only
  QuantParams quant;
  std::string meaning;  // from the model card
  // A constant whose contents depend on a size re-set at generation time
  // (--dim): kept out of the weights blob, so every size shares one blob.
  bool sized = false;

  int64_t elements() const;
  size_t bytes() const { return static_cast<size_t>(elements()) * dtype_size(dtype); }
  bool is_constant() const { return kind == TensorKind::kConstant; }
  template <class T>
  const T* as() const {
    return reinterpret_cast<const T*>(data.data());
  }
  // Integer contents of a constant (any integer dtype) widened to int64.
  std::vector<int64_t> ints() const;
  std::vector<double> reals() const;
};

struct Graph;

struct Attribute {
  int64_t i = 0;
  float f = 0.0f;
  std::string s;
  std::vector<int64_t> ints;
  std::vector<float> floats;
  std::optional<Tensor> t;
};

// How a lowered node runs: emitted as C++ for the generated model, and run on
// the host to fold constants. Both are made together from the same kernel
// parameters, so a folded value is what the generated code would compute.
struct KernelCall {
  // Statement(s) given the pointer expressions of inputs and outputs
  // (empty string for an absent optional operand).
  std::function<std::string(const std::vector<std::string>& in,
                            const std::vector<std::string>& out)>
      emit;
  std::function<void(const std::vector<const void*>& in, const std::vector<void*>& out)> host;
  // Output 0 is input 0's bytes under another shape (Reshape and friends).
  bool alias = false;
  // Output 0 may share input 0's buffer (same size, elementwise).
  bool in_place_ok = false;
  // The kernel returns a count of out-of-range indices to accumulate.
  bool counts_index_errors = false;
  // The kernel returns a count of saturated (NaN, inf, out-of-range) inputs
  // of the fixed-point path's boundary to accumulate.
  bool counts_saturations = false;
  // Kernel headers beyond the record's (the fixed-point path's q_*.h).
  std::vector<std::string> headers{};
};

struct Node {
  std::string name;
  std::string op;
  std::vector<int> inputs;  // tensor ids, -1 for an absent optional input
  std::vector<int> outputs;
  std::map<std::string, Attribute> attributes;
  KernelCall call;
  bool in_init = false;  // hoisted: depends only on static inputs and constants
  // A pass-made node's lowering on the fixed-point path (the pass knows the
  // pattern it matched; fuse_attention.cc sets it for I2xGatv2).
  std::function<void(Graph&, Node&)> lower_fixed{};

  bool has(const std::string& a) const { return attributes.count(a) != 0; }
  int64_t attr_i(const std::string& a, int64_t fallback) const;
  float attr_f(const std::string& a, float fallback) const;
  std::vector<int64_t> attr_ints(const std::string& a, std::vector<int64_t> fallback = {}) const;
  std::string attr_s(const std::string& a, const std::string& fallback) const;
};

// A failure at generation time, naming the node and the reason.
class GenerationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Graph {
  std::string name;
  int opset = 17;  // of the default domain
  std::vector<Tensor> tensors;
  std::vector<Node> nodes;
  std::vector<int> inputs;  // run() and init() inputs, card order
  std::vector<int> outputs;
  std::map<std::string, int64_t> sizes;  // model card `sizes`
  // The card's shape of each output (empty when the card has none), checked
  // against the inferred shapes after the passes.
  std::vector<std::vector<int64_t>> output_card_shapes;
  std::unordered_map<std::string, int> by_name;

  int add_tensor(Tensor t);
  int find(const std::string& name) const;  // -1 when absent
  Tensor& at(int id) { return tensors.at(static_cast<size_t>(id)); }
  const Tensor& at(int id) const { return tensors.at(static_cast<size_t>(id)); }
};

std::string shape_string(const std::vector<int64_t>& shape);

// Who writes and who reads each tensor of a graph, for the passes that match
// patterns. A snapshot: rebuild it after a pass changes the graph.
class GraphUses {
 public:
  explicit GraphUses(const Graph& g);
  // The node that writes tensor `id`; null for graph inputs and constants.
  const Node* producer(int id) const;
  int producer_index(int id) const { return producer_[static_cast<size_t>(id)]; }
  // The index of the one node that reads `id`, or -1 when none, several, or a
  // graph output (which a fusion must not swallow) read it.
  int sole_consumer(int id) const;
  // The node at `index`, null for -1 (as sole_consumer and producer_index return).
  const Node* node(int index) const;

 private:
  const Graph& g_;
  std::vector<int> producer_;
  std::vector<std::vector<int>> readers_;  // node indices; -1 stands for a graph output
};

}  // namespace i2x::codegen
