// Arena planning: lifetimes from the schedule, then greedy-by-size placement
// (largest buffer first, at the lowest offset free for its whole lifetime),
// as TFLM's and TVM's planners do. Two arenas: the persistent one (what
// init() leaves for run(): the model object's own bytes) and scratch
// (everything that lives within one init() or run() call: the caller's
// workspace, which models that never run at once may share).
#pragma once

#include <cstdint>
#include <vector>

#include "i2x/codegen/ir.h"

namespace i2x::codegen {

inline constexpr int64_t kArenaAlignment = 64;

// Where a tensor's bytes live in the generated model.
enum class Storage { kNone, kInput, kConstant, kArena };

struct Buffer {
  int64_t size = 0;         // bytes, rounded up to kArenaAlignment
  int first = 0;            // schedule step that writes it first
  int last = 0;             // schedule step that reads it last
  int64_t offset = -1;      // within its arena
  bool persistent = false;  // written in init(), read by run(): outlives a call
};

struct MemoryPlan {
  std::vector<int>
      owner;  // per tensor: the tensor whose storage it uses (itself, or an alias's source)
  std::vector<Storage> storage;  // per tensor, of its owner
  std::vector<int> buffer_of;    // per owner tensor in the arena: index into buffers, else -1
  std::vector<Buffer> buffers;
  int64_t persistent_bytes = 0;  // the persistent arena
  int64_t scratch_bytes = 0;     // the scratch workspace
  int64_t arena_bytes = 0;       // both
  int64_t peak_live_bytes = 0;   // the lower bound any placement of these lifetimes needs
  int in_place = 0;              // outputs that reuse their input's buffer
};

// Places the buffers of `intervals` and returns the arena size.
int64_t place_greedy_by_size(std::vector<Buffer>& buffers);
// max over steps of the bytes live at that step.
int64_t peak_live(const std::vector<Buffer>& buffers);

// The schedule is g.nodes in order (init() nodes first). Static inputs are
// copied into the arena by init() and, like every init() result run() reads,
// live for good in the persistent arena; graph outputs live to the end of
// run(); the rest is scratch.
MemoryPlan plan_memory(const Graph& g);

}  // namespace i2x::codegen
