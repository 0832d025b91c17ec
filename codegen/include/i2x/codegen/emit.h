// Emission of one header and one source per model.
#pragma once

#include <string>

#include "i2x/codegen/ir.h"
#include "i2x/codegen/passes.h"
#include "i2x/codegen/planner.h"

namespace i2x::codegen {

struct EmitOptions {
  std::string class_name = "Model";
  std::string name_space = "i2x::model";
  std::string header_include;  // how the source includes the header
};

struct EmittedModel {
  std::string header;
  std::string source;
};

// A C++ identifier for a tensor name (card and ONNX names may hold '.', '/', ':').
std::string identifier(const std::string& name);

EmittedModel emit_model(const Graph& g, const MemoryPlan& plan, const PassStats& stats,
                        const EmitOptions& options);

}  // namespace i2x::codegen
