// The whole generator: import, passes, planning, emission.
#pragma once

#include <string>

#include "i2x/codegen/emit.h"
#include "i2x/codegen/ir.h"
#include "i2x/codegen/onnx_import.h"
#include "i2x/codegen/passes.h"
#include "i2x/codegen/planner.h"
#include "i2x/codegen/quantize.h"

namespace i2x::codegen {

struct Generated {
  Graph graph;
  PassStats stats;
  MemoryPlan plan;
  EmittedModel code;
  bool fixed_point = false;
  QuantizeStats quant;
};

Generated generate(const std::string& onnx_path, const std::string& card_path,
                   const PassOptions& passes, const EmitOptions& emit,
                   const ImportOptions& import = {});

// A JSON report: op counts, arena size against its lower bound, pass stats.
std::string report_json(const Generated& m);

}  // namespace i2x::codegen
