// Per-operator shape inference and lowering to kernel calls.
#pragma once

#include <string>
#include <vector>

#include "i2x/codegen/ir.h"

namespace i2x::codegen {

// Operators the generator lowers (some only fold at generation time).
const std::vector<std::string>& supported_ops();

// Infers the node's output dtypes and shapes and sets node.call. Ops that
// only exist to compute shapes (Shape, ConstantOfShape, Range, Constant)
// write constant outputs directly and leave call.emit empty. Throws
// GenerationError naming the node and the reason.
void lower_node(Graph& g, Node& node);

}  // namespace i2x::codegen
