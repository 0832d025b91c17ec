// Reads an ONNX model and its model card (JSON beside it) into the IR.
#pragma once

#include <string>

#include "i2x/codegen/ir.h"

namespace i2x::codegen {

// The card names the static inputs (computed once in init()), fixes every
// input's shape and carries `sizes`; without a card every input is per-cycle
// and must have a static shape in the ONNX file. Throws GenerationError.
Graph import_model(const std::string& onnx_path, const std::string& card_path);

}  // namespace i2x::codegen
