// The fixed-point path: quant/'s parameter file (quant/README.md) read and
// checked against the ONNX file, and the pass that turns the float graph
// (after fusion, folding and hoisting) into the integer one.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "i2x/codegen/ir.h"

namespace i2x::codegen {

struct QuantEntry {
  std::string kind;   // activation, view, weight, bias, mask, accumulator, constant, ...
  std::string dtype;  // int8, int16, int32, float
  std::vector<double> scales;
  std::string same_as;
  std::vector<int8_t> codes;  // a weight's calibrated int8 codes (base64 "codes"), if any
};

struct QuantFile {
  std::string path;
  std::map<std::string, QuantEntry> tensors;
};

// Reads quant_params.json (format i2x-quant-params/1); GenerationError when
// its onnx_sha256 is not the SHA-256 of `onnx_bytes` (another model), or the
// file is not that format.
QuantFile load_quant_params(const std::string& path, const std::string& onnx_path,
                            const std::string& onnx_sha256);

struct QuantizeStats {
  // Per kernel call: name, op, the storage type of its output(s).
  std::vector<std::string> lines;
  int quantized_inputs = 0;
  int masks = 0;
  int dequantized_outputs = 0;
  int bounded_products = 0;   // int32 products without a calibrated range: int16 at their bound
  int fused_activations = 0;  // LayerNorm -> Relu / LeakyRelu pairs made one call
};

// Every tensor gets its storage type and scale (activations from the file,
// views their source's, masks uint8 0/1, accumulators int32), float
// constants of MatMul / Gemm become int8 per output channel, graph inputs
// are quantized at the boundary (I2xQuantize) and float outputs dequantized
// (I2xDequantize); every node is lowered again on its integer path.
// The file's weight codes (quant.gptq) onto their float constants, checked
// against each (one code per element, one scale per output column): before
// the passes, so that a pass merging two weights can tell whether they round
// alike. GenerationError naming the weight otherwise.
void attach_weight_codes(Graph& g, const QuantFile& q);

// A float constant [K, N] as a new int8 constant, one scale per column
// (max |w| / 127, quant/scheme.py's weight_scales), codes rounded half to
// even, or the calibration's codes where the constant carries them (they
// must be at those scales); transposed: the constant is [N, K] (Gemm's
// transB). Returns its id.
int quantize_weight_int8(Graph& g, int id, bool transposed);

// A float constant as a new int16 constant at scale max |c| / 32767.
int quantize_constant_int16(Graph& g, int id);

void quantize_graph(Graph& g, const QuantFile& q, QuantizeStats* stats);

}  // namespace i2x::codegen
