// Reads an ONNX model and its model card (JSON beside it) into the IR.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "i2x/codegen/ir.h"

namespace i2x::codegen {

// The card names the static inputs (computed once in init()), fixes every
// input's shape and carries `sizes`; without a card every input is per-cycle
// and must have a static shape in the ONNX file. Throws GenerationError.
//
// With a card, the ONNX file must match it: onnx_sha256 (when the card has
// one), every input and output by name, dtype and shape.
struct ImportOptions {
  // Card size name -> value to generate for (e.g. N_max=64): the leading dim
  // of every per-cycle input and output that has the card's value, and every
  // constant baked from it by the exporter (Reshape targets, uniform fills),
  // take the new value; anything else holding that size fails generation.
  std::map<std::string, int64_t> dims;
  std::string write_onnx;  // write the (re-sized) ONNX file here, for peers
  // quant/'s parameter file (quant_params.json): generate the fixed-point
  // model (codegen/src/quantize.cc); empty for the float model.
  std::string quant_params;
};

// The SHA-256 of a file, lower-case hex (the card's and the quant file's onnx_sha256).
std::string file_sha256(const std::string& path);

Graph import_model(const std::string& onnx_path, const std::string& card_path,
                   const ImportOptions& options = {});

}  // namespace i2x::codegen
