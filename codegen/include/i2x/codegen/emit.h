// Emission of one header and one source per model.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "i2x/codegen/ir.h"
#include "i2x/codegen/passes.h"
#include "i2x/codegen/planner.h"

namespace i2x::codegen {

struct EmitOptions {
  std::string class_name = "Model";
  std::string name_space = "i2x::model";
  std::string header_include;  // how the source includes the header
  // Constants beyond this many bytes go to a binary blob file that the
  // source links in with .incbin instead of text arrays (compile time).
  int64_t blob_threshold_bytes = 256 * 1024;
  std::string blob_path;  // absolute path of that file (required above the threshold)
  // Debug taps (--taps): after every kernel call the class calls a
  // caller-set hook with each output tensor (name, dtype, bytes, scale), for
  // the layer-by-layer float-vs-fixed report. Off: the code is unchanged.
  bool taps = false;
};

struct EmittedModel {
  std::string header;
  std::string source;
  std::vector<uint8_t> blob;  // write to EmitOptions::blob_path when not empty
  std::string blob_hash;      // FNV-1a of the blob, names its symbols
  int64_t weight_bytes = 0;   // kWeightBytes: the constants the code reads
};

// A C++ identifier for a tensor name (card and ONNX names may hold '.', '/', ':').
std::string identifier(const std::string& name);

EmittedModel emit_model(const Graph& g, const MemoryPlan& plan, const PassStats& stats,
                        const EmitOptions& options);

}  // namespace i2x::codegen
