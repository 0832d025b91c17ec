// Fused attention: I2xGatv2, which fuse_gatv2_attention (fuse_attention.cc)
// makes from the exporter's GATv2 pattern and lowers itself (its call is
// built from the match, not from ONNX attributes).
#include "common.h"

namespace i2x::codegen::ops {

std::vector<OpRecord> attention_ops() {
  return {
      {.name = "I2xGatv2",
       .headers = {"gatv2"},
       // query, bias, weight, then (rows, index) per key and value source
       .runtime_inputs = reads_all_inputs(),
       .listing = OpListing::kInternal},
      {.name = "I2xGatv2WideKeys",  // fuse_attention.cc: a key source's wide terms, once
       .headers = {"q_gatv2_attention_vec"},
       .runtime_inputs = reads_all_inputs(),
       .listing = OpListing::kInternal},
      {.name = "I2xSdpa",  // fuse_dot_product_attention.cc
       .headers = {"sdpa"},
       .runtime_inputs = reads_all_inputs(),  // q, kT, v, bias
       .listing = OpListing::kInternal},
  };
}

}  // namespace i2x::codegen::ops
