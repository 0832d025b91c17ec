// Graph passes, run in this order by run_passes().
#pragma once

#include "i2x/codegen/ir.h"

namespace i2x::codegen {

struct PassOptions {
  bool fuse = true;
};

struct PassStats {
  int folded = 0;   // nodes evaluated at generation time
  int fused = 0;    // nodes absorbed into a fused kernel
  int removed = 0;  // dead nodes dropped
  int hoisted = 0;  // nodes moved into init()
};

// Shape inference + lowering of every node in order, evaluating at
// generation time every node whose inputs are all constant.
void lower_and_fold(Graph& g, PassStats* stats);
// MatMul + Add(bias over the last axis) [+ Relu/LeakyRelu/Sigmoid/Tanh], and
// Gemm + activation, become one kernel call with an epilogue.
void fuse_matmul_bias_activation(Graph& g, PassStats* stats);
// Drops nodes no graph output depends on.
void eliminate_dead_nodes(Graph& g, PassStats* stats);
// Marks every node that depends only on static inputs and constants.
void hoist_static(Graph& g, PassStats* stats);

PassStats run_passes(Graph& g, const PassOptions& options);

}  // namespace i2x::codegen
