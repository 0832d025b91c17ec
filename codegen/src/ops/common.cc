#include "common.h"

#include <algorithm>
#include <cmath>

namespace i2x::codegen::ops {
namespace {

std::string ints_literal(const int64_t* v, int count) {
  std::vector<int64_t> values(v, v + count);
  return fmt::format("{{{}}}", fmt::join(values, ", "));
}

}  // namespace

[[noreturn]] void fail(const Node& n, const std::string& why) {
  throw GenerationError(fmt::format("node '{}' ({}): {}", n.name, n.op, why));
}

const Tensor& input(const Graph& g, const Node& n, size_t i) {
  if (i >= n.inputs.size() || n.inputs[i] < 0) fail(n, fmt::format("input {} is missing", i));
  return g.at(n.inputs[i]);
}

bool has_input(const Node& n, size_t i) { return i < n.inputs.size() && n.inputs[i] >= 0; }

Tensor& output(Graph& g, const Node& n, size_t i, DType dtype, Shape shape) {
  if (i >= n.outputs.size() || n.outputs[i] < 0) fail(n, fmt::format("output {} is missing", i));
  Tensor& t = g.at(n.outputs[i]);
  t.dtype = dtype;
  t.shape = std::move(shape);
  t.shape_known = true;
  return t;
}

bool has_output(const Node& n, size_t i) { return i < n.outputs.size() && n.outputs[i] >= 0; }

std::vector<int64_t> constant_ints(const Graph& g, const Node& n, size_t i, const char* what) {
  const Tensor& t = input(g, n, i);
  if (!t.is_constant()) {
    fail(n, fmt::format("{} (input '{}') must be a constant at generation time", what, t.name));
  }
  return t.ints();
}

int64_t normalize_axis(const Node& n, int64_t axis, int64_t rank) {
  const int64_t a = axis < 0 ? axis + rank : axis;
  if (a < 0 || a >= rank) fail(n, fmt::format("axis {} is out of range for rank {}", axis, rank));
  return a;
}

int64_t product(const Shape& s, size_t begin, size_t end) {
  int64_t p = 1;
  for (size_t i = begin; i < end && i < s.size(); ++i) p *= s[i];
  return p;
}

Shape contiguous_strides(const Shape& s) {
  Shape strides(s.size(), 1);
  for (size_t i = s.size(); i-- > 1;) strides[i - 1] = strides[i] * s[i];
  return strides;
}

Shape broadcast(const Node& n, const std::vector<Shape>& shapes) {
  size_t rank = 0;
  for (const auto& s : shapes) rank = std::max(rank, s.size());
  Shape out(rank, 1);
  for (const auto& s : shapes) {
    for (size_t i = 0; i < s.size(); ++i) {
      int64_t& o = out[rank - s.size() + i];
      const int64_t d = s[i];
      if (d == o || d == 1) continue;
      if (o == 1) {
        o = d;
        continue;
      }
      fail(n, fmt::format("shapes do not broadcast: {} against {}", shape_string(s),
                          shape_string(out)));
    }
  }
  return out;
}

// Strides of an operand of shape `s` read along `out` (right-aligned, 0 where
// broadcast).
Shape broadcast_strides(const Shape& s, const Shape& out) {
  Shape strides(out.size(), 0);
  const Shape own = contiguous_strides(s);
  for (size_t i = 0; i < s.size(); ++i) {
    const size_t o = out.size() - s.size() + i;
    strides[o] = s[i] == 1 ? 0 : own[i];
  }
  return strides;
}

// Drops unit dimensions and merges neighbours every operand walks
// contiguously, so most walks end up rank 1 or 2.
k::BroadcastShape make_walk(const Node& n, const Shape& dims, const std::vector<Shape>& strides) {
  Shape d;
  std::vector<Shape> s(strides.size());
  for (size_t i = 0; i < dims.size(); ++i) {
    if (dims[i] == 1) continue;
    bool merge = !d.empty();
    for (size_t o = 0; merge && o < strides.size(); ++o) {
      merge = s[o].back() == strides[o][i] * dims[i];
    }
    if (merge) {
      d.back() *= dims[i];
      for (size_t o = 0; o < strides.size(); ++o) s[o].back() = strides[o][i];
    } else {
      d.push_back(dims[i]);
      for (size_t o = 0; o < strides.size(); ++o) s[o].push_back(strides[o][i]);
    }
  }
  if (d.size() > static_cast<size_t>(k::kMaxRank)) {
    fail(n, fmt::format("needs a walk of rank {} (at most {} supported)", d.size(), k::kMaxRank));
  }
  k::BroadcastShape w;
  w.rank = static_cast<int>(d.size());
  for (size_t i = 0; i < d.size(); ++i) {
    w.dims[i] = d[i];
    for (size_t o = 0; o < strides.size(); ++o) w.strides[o][i] = s[o][i];
  }
  return w;
}

std::string walk_literal(const k::BroadcastShape& w) {
  return fmt::format("i2x::kernels::BroadcastShape{{{}, {}, {{{}, {}, {}}}}}", w.rank,
                     ints_literal(w.dims, w.rank), ints_literal(w.strides[0], w.rank),
                     ints_literal(w.strides[1], w.rank), ints_literal(w.strides[2], w.rank));
}

// An exact C++ literal of `v` as type `t`.
std::string value_literal(DType t, double v) {
  const std::string type = dtype_cpp_type(t);
  if (t == DType::kFloat || t == DType::kDouble) {
    if (std::isnan(v)) return fmt::format("std::numeric_limits<{}>::quiet_NaN()", type);
    if (std::isinf(v)) {
      return fmt::format("{}std::numeric_limits<{}>::infinity()", v < 0 ? "-" : "", type);
    }
    return fmt::format("static_cast<{}>({:a})", type,
                       t == DType::kFloat ? static_cast<double>(static_cast<float>(v)) : v);
  }
  if (t == DType::kBool) return v != 0 ? "true" : "false";
  return fmt::format("static_cast<{}>({}LL)", type, static_cast<long long>(v));
}

}  // namespace i2x::codegen::ops
