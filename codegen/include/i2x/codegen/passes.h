// Graph passes, run in this order by run_passes().
#pragma once

#include <string>
#include <vector>

#include "i2x/codegen/ir.h"

namespace i2x::codegen {

struct PassOptions {
  bool fuse = true;
  bool fuse_attention = true;
};

struct PassStats {
  int folded = 0;   // nodes evaluated at generation time
  int fused = 0;    // nodes absorbed into a fused kernel
  int removed = 0;  // dead nodes dropped
  int merged = 0;   // nodes computing what an earlier node computes
  int hoisted = 0;  // nodes moved into init()
  // One line per attention candidate (each Softmax): fused, or why not.
  std::vector<std::string> attention;
  // One line per GATv2 block canonicalisation rewrote (its forms), or could not.
  std::vector<std::string> canonicalised;
};

// Shape inference + lowering of every node in order, evaluating at
// generation time every node whose inputs are all constant.
void lower_and_fold(Graph& g, PassStats* stats);
// MatMul + Add(bias over the last axis) [+ Relu/LeakyRelu/Sigmoid/Tanh], and
// Gemm + activation, become one kernel call with an epilogue.
void fuse_matmul_bias_activation(Graph& g, PassStats* stats);
// A W + B W (+ c) with one constant W (by value) and A, B of one shape
// becomes (A + B) W (+ c): the exporter projects keys and their edges apart.
void factor_shared_matmul(Graph& g, PassStats* stats);
// A node computing what an earlier node computes (same op, inputs and
// attributes) is dropped and its consumers read the earlier outputs: the
// factoring above makes one (A + B) per projection of the same A and B.
void eliminate_common_subexpressions(Graph& g, PassStats* stats);
// GATv2 attention (gather, edge add, LeakyReLU, score projection, masked
// softmax over the keys, weighted sum) becomes one I2xGatv2 kernel call where
// the exporter's pattern matches exactly; elsewhere the unfused ops stay.
void fuse_gatv2_attention(Graph& g, PassStats* stats);
// GATv2 written other ways (heads split before the score, keys-major, the
// mask by Where or on a kept axis) rewritten into the form the fusion above
// matches (canonicalize_attention.cc); canonical or unknown forms stay.
void canonicalize_gatv2_attention(Graph& g, PassStats* stats);
// Scaled dot-product attention (MatMul, scale, mask, Softmax over the keys,
// MatMul), as torch.nn.MultiheadAttention exports it, becomes one I2xSdpa
// call that scores one block of queries at a time.
void fuse_dot_product_attention(Graph& g, PassStats* stats);
// MatMul(Cast(Equal(Unsqueeze(I, -1), arange(K))), X), the one-hot
// permutation of the per-agent mode sort (model.py), becomes
// GatherElements(X, Expand(Unsqueeze(I, -1))) along X's second-last axis: an
// exact copy instead of K products (out-of-range indices read 0 as the
// product gives, and are counted). rewrite_matmul.cc.
void gather_one_hot_matmul(Graph& g, PassStats* stats);
// MatMul(C, X) with C a constant matrix [T, m] on the left (the smooth
// decoder's Bernstein basis) becomes Transpose(MatMul(Transpose(X), C^T)):
// the constant on the right, where both paths have weight kernels (the
// fixed-point path's int8 weight per output channel: per row of C).
void move_constant_to_the_right(Graph& g, PassStats* stats);
// Drops nodes no graph output depends on.
void eliminate_dead_nodes(Graph& g, PassStats* stats);
// Marks every node that depends only on static inputs and constants.
void hoist_static(Graph& g, PassStats* stats);
// Moves the init() nodes ahead of run()'s, keeping the order within each:
// the planner keeps what init() computes for run() in the persistent part
// only when init() is a prefix of the schedule. Every pass that adds nodes
// calls it last.
void schedule_init_first(Graph& g);

PassStats run_passes(Graph& g, const PassOptions& options);

}  // namespace i2x::codegen
