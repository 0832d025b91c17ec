#include "i2x/codegen/planner.h"

#include <algorithm>
#include <numeric>

namespace i2x::codegen {
namespace {

int64_t align(int64_t bytes) {
  return (bytes + kArenaAlignment - 1) / kArenaAlignment * kArenaAlignment;
}

int find_owner(std::vector<int>& owner, int t) {
  while (owner[static_cast<size_t>(t)] != t) {
    owner[static_cast<size_t>(t)] = owner[static_cast<size_t>(owner[static_cast<size_t>(t)])];
    t = owner[static_cast<size_t>(t)];
  }
  return t;
}

}  // namespace

int64_t place_greedy_by_size(std::vector<Buffer>& buffers) {
  std::vector<size_t> order(buffers.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return buffers[a].size > buffers[b].size; });
  std::vector<size_t> placed;
  int64_t arena = 0;
  for (size_t i : order) {
    Buffer& b = buffers[i];
    std::vector<const Buffer*> live;
    for (size_t p : placed) {
      const Buffer& o = buffers[p];
      if (o.first <= b.last && b.first <= o.last) live.push_back(&o);
    }
    std::sort(live.begin(), live.end(),
              [](const Buffer* x, const Buffer* y) { return x->offset < y->offset; });
    int64_t offset = 0;
    for (const Buffer* o : live) {
      if (o->offset >= offset + b.size) break;  // the gap before o fits
      offset = std::max(offset, o->offset + o->size);
    }
    b.offset = offset;
    arena = std::max(arena, offset + b.size);
    placed.push_back(i);
  }
  return arena;
}

int64_t peak_live(const std::vector<Buffer>& buffers) {
  int last = 0;
  int first = 0;
  for (const Buffer& b : buffers) {
    last = std::max(last, b.last);
    first = std::min(first, b.first);
  }
  int64_t peak = 0;
  for (int step = first; step <= last; ++step) {
    int64_t live = 0;
    for (const Buffer& b : buffers) {
      if (b.first <= step && step <= b.last) live += b.size;
    }
    peak = std::max(peak, live);
  }
  return peak;
}

MemoryPlan plan_memory(const Graph& g) {
  const size_t count = g.tensors.size();
  MemoryPlan plan;
  plan.owner.resize(count);
  std::iota(plan.owner.begin(), plan.owner.end(), 0);
  for (const Node& n : g.nodes) {
    if (n.call.alias) plan.owner[static_cast<size_t>(n.outputs[0])] = n.inputs[0];
  }
  const int steps = static_cast<int>(g.nodes.size());
  const int end = steps;  // a pseudo-step after run(): graph outputs are copied out there
  int init_end = 0;
  while (init_end < steps && g.nodes[static_cast<size_t>(init_end)].in_init) ++init_end;
  // An init() node after a run() node would be planned as run()'s scratch
  // and overwritten between init() and run() (schedule_init_first).
  for (int s = init_end; s < steps; ++s) {
    if (g.nodes[static_cast<size_t>(s)].in_init)
      throw GenerationError("planner: init() node '" + g.nodes[static_cast<size_t>(s)].name +
                            "' is scheduled after run()'s first node");
  }

  std::vector<int> first(count, -1);
  std::vector<int> last(count, -1);
  auto use = [&](int t, int step) {
    const int o = find_owner(plan.owner, t);
    last[static_cast<size_t>(o)] = std::max(last[static_cast<size_t>(o)], step);
  };
  // Static inputs are copied in at the start of init(); they outlive init()
  // only when run() reads them.
  for (size_t i = 0; i < count; ++i) {
    if (g.tensors[i].kind == TensorKind::kStaticInput) {
      first[i] = -1;
      last[i] = -1;
    }
  }
  for (int s = 0; s < steps; ++s) {
    const Node& n = g.nodes[static_cast<size_t>(s)];
    for (int id : n.inputs) {
      if (id < 0) continue;
      // run() reads what init() made: that must outlive every cycle.
      const int o = find_owner(plan.owner, id);
      const TensorKind kind = g.tensors[static_cast<size_t>(o)].kind;
      use(id, (s >= init_end && first[static_cast<size_t>(o)] < init_end &&
               (kind == TensorKind::kIntermediate || kind == TensorKind::kStaticInput))
                  ? end
                  : s);
    }
    for (int id : n.outputs) {
      if (id < 0) continue;
      if (first[static_cast<size_t>(id)] < 0) first[static_cast<size_t>(id)] = s;
      use(id, s);
    }
    // In place: an elementwise output takes over its input's buffer when the
    // input is an arena buffer of the same size read last here.
    if (n.call.in_place_ok && !n.call.alias && n.outputs[0] >= 0 && n.inputs[0] >= 0) {
      const int in = find_owner(plan.owner, n.inputs[0]);
      const Tensor& src = g.tensors[static_cast<size_t>(in)];
      const Tensor& dst = g.tensors[static_cast<size_t>(n.outputs[0])];
      const bool reads_later = [&] {
        for (int later = s + 1; later < steps; ++later) {
          for (int id : g.nodes[static_cast<size_t>(later)].inputs) {
            if (id >= 0 && find_owner(plan.owner, id) == in) return true;
          }
        }
        return std::any_of(g.outputs.begin(), g.outputs.end(),
                           [&](int o) { return find_owner(plan.owner, o) == in; });
      }();
      const bool crosses_init = first[static_cast<size_t>(in)] < init_end && s >= init_end;
      if (src.kind == TensorKind::kIntermediate && !reads_later && !crosses_init &&
          src.bytes() == dst.bytes()) {
        plan.owner[static_cast<size_t>(n.outputs[0])] = in;
        ++plan.in_place;
      }
    }
  }
  for (int id : g.outputs) use(id, end);

  plan.storage.assign(count, Storage::kNone);
  plan.buffer_of.assign(count, -1);
  for (size_t i = 0; i < count; ++i) {
    const int o = find_owner(plan.owner, static_cast<int>(i));
    const Tensor& t = g.tensors[static_cast<size_t>(o)];
    switch (t.kind) {
      case TensorKind::kConstant:
        plan.storage[i] = Storage::kConstant;
        break;
      case TensorKind::kInput:
        plan.storage[i] = Storage::kInput;
        break;
      case TensorKind::kStaticInput:
      case TensorKind::kIntermediate:
        plan.storage[i] = last[static_cast<size_t>(o)] >= 0 || t.kind == TensorKind::kStaticInput
                              ? Storage::kArena
                              : Storage::kNone;
        break;
    }
    if (o != static_cast<int>(i) || plan.storage[i] != Storage::kArena) continue;
    Buffer b;
    b.size = align(std::max<int64_t>(static_cast<int64_t>(t.bytes()), 1));
    b.first = first[i];
    b.last = std::max(last[i], first[i]);
    plan.buffer_of[i] = static_cast<int>(plan.buffers.size());
    plan.buffers.push_back(b);
  }
  // A buffer live across the end of init() holds what run() reads of it.
  for (Buffer& b : plan.buffers) b.persistent = b.first < init_end && b.last >= init_end;
  for (const bool persistent : {true, false}) {
    std::vector<Buffer> part;
    for (const Buffer& b : plan.buffers) {
      if (b.persistent == persistent) part.push_back(b);
    }
    (persistent ? plan.persistent_bytes : plan.scratch_bytes) = place_greedy_by_size(part);
    size_t next = 0;
    for (Buffer& b : plan.buffers) {
      if (b.persistent == persistent) b.offset = part[next++].offset;
    }
  }
  plan.arena_bytes = plan.persistent_bytes + plan.scratch_bytes;
  plan.peak_live_bytes = peak_live(plan.buffers);
  return plan;
}

}  // namespace i2x::codegen
