// Per-operator shape inference and lowering to kernel calls: one
// registration record per operator (codegen/src/ops/<family>.cc), which is
// everything the generator knows about it.
#pragma once

#include <initializer_list>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "i2x/codegen/ir.h"

namespace i2x::codegen {

// The numeric path a lowering implements. kFloat is the path without
// quantization parameters (float tensors, and the integer index and mask
// tensors beside them); kInt8 and kInt16 are the fixed-point path's storage
// types, which no record lowers yet. A node takes kInt8 / kInt16 when one of
// its tensors carries quantization parameters of that dtype.
enum class NumericPath { kFloat, kInt8, kInt16 };
std::string numeric_path_name(NumericPath p);  // "float", "int8", "int16"

// Infers the node's output dtypes and shapes and sets node.call.
using Lowering = void (*)(Graph&, Node&);

// Which inputs the emitted kernel call reads at run time. Inputs it does not
// read (a Reshape's target, a Slice's bounds, TopK's K) went into the call's
// parameters at generation time: no constant is emitted for them.
struct RuntimeInputs {
  bool all = false;
  std::vector<size_t> indices{};
  bool reads(size_t input) const;
};
RuntimeInputs reads_all_inputs();
RuntimeInputs reads_inputs(std::initializer_list<size_t> indices);

enum class OpListing {
  kLowered,   // lowered to a kernel call (or a view); listed by --list-ops
  kFoldOnly,  // computes shapes or constants at generation time only; listed
  kInternal,  // made by a pass (fused kernels), never read from ONNX; not listed
};

struct OpRecord {
  std::string name{};  // the ONNX op_type (or the internal op a pass makes)
  // Shape inference + lowering, per numeric path it supports. Empty for an
  // internal op whose pass sets the call itself (I2xGatv2).
  std::vector<std::pair<NumericPath, Lowering>> lowerings{};
  // Attributes it understands; any other fails generation rather than being
  // silently ignored.
  std::set<std::string> attributes{};
  // Kernel headers the emitted call needs ("matmul" for i2x/kernels/matmul.h).
  std::vector<std::string> headers{};
  RuntimeInputs runtime_inputs{};
  OpListing listing = OpListing::kLowered;

  Lowering lowering_for(NumericPath p) const;  // nullptr when not supported
};

// Every record, sorted by name (codegen/src/ops/registry.cc collects the
// families). Names are unique.
const std::vector<OpRecord>& op_records();
// The record of `op`, nullptr when no family registers it.
const OpRecord* find_op(const std::string& op);

// Operators the generator reads from ONNX (kLowered and kFoldOnly), sorted.
const std::vector<std::string>& supported_ops();

// The numeric path of a node: from its tensors' quantization parameters.
NumericPath numeric_path(const Graph& g, const Node& node);

// Infers the node's output dtypes and shapes and sets node.call. Ops that
// only exist to compute shapes (Shape, ConstantOfShape, Range, Constant)
// write constant outputs directly and leave call.emit empty. Throws
// GenerationError naming the node and the reason.
void lower_node(Graph& g, Node& node);

namespace ops {
// Fixed point, after every node is lowered: a LayerNormalization whose only
// reader is a Relu / LeakyRelu (same stage, integer output, not a graph
// output) takes it into its epilogue (q_layer_norm_leaky_relu_vec, the two
// ops' bits) and the activation node goes. Returns how many were fused.
int fuse_q_layer_norm_activations(Graph& g);
}  // namespace ops

}  // namespace i2x::codegen
