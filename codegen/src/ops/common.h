// Helpers every operator family's lowering uses (codegen/src/ops/*.cc):
// operand access, shape arithmetic, broadcast walks and C++ literals.
#pragma once

#include <fmt/format.h>

#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "i2x/codegen/ir.h"
#include "i2x/codegen/ops.h"
#include "i2x/kernels/shape.h"

namespace i2x::codegen::ops {
namespace k = i2x::kernels;

using Shape = std::vector<int64_t>;
using Ins = std::vector<const void*>;
using Outs = std::vector<void*>;
using Strings = std::vector<std::string>;

[[noreturn]] void fail(const Node& n, const std::string& why);
// Input i (it must be present) and whether an optional one is.
const Tensor& input(const Graph& g, const Node& n, size_t i);
bool has_input(const Node& n, size_t i);
// Sets output i's dtype and shape.
Tensor& output(Graph& g, const Node& n, size_t i, DType dtype, Shape shape);
bool has_output(const Node& n, size_t i);
// The integer contents of input i, which must be a constant at generation time.
std::vector<int64_t> constant_ints(const Graph& g, const Node& n, size_t i, const char* what);
int64_t normalize_axis(const Node& n, int64_t axis, int64_t rank);
int64_t product(const Shape& s, size_t begin, size_t end);
Shape contiguous_strides(const Shape& s);
// The broadcast of `shapes` (numpy rules), failing the node when they do not.
Shape broadcast(const Node& n, const std::vector<Shape>& shapes);
// Strides of an operand of shape `s` read along `out` (right-aligned, 0 where
// broadcast).
Shape broadcast_strides(const Shape& s, const Shape& out);
// Drops unit dimensions and merges neighbours every operand walks
// contiguously, so most walks end up rank 1 or 2.
k::BroadcastShape make_walk(const Node& n, const Shape& dims, const std::vector<Shape>& strides);
std::string walk_literal(const k::BroadcastShape& w);
// An exact C++ literal of `v` as type `t`.
std::string value_literal(DType t, double v);
inline std::string t1(DType a) { return dtype_cpp_type(a); }
inline bool is_float(DType t) { return t == DType::kFloat || t == DType::kDouble; }

template <class T>
const T* cin(const Ins& in, size_t i) {
  return static_cast<const T*>(in[i]);
}
template <class T>
T* cout_(const Outs& out, size_t i) {
  return static_cast<T*>(out[i]);
}

// A record lowered on the float path only (every record today).
inline std::vector<std::pair<NumericPath, Lowering>> float_path(Lowering lower) {
  return {{NumericPath::kFloat, lower}};
}

// The families, one file each; registry.cc collects them.
std::vector<OpRecord> elementwise_ops();    // elementwise.cc
std::vector<OpRecord> matmul_ops();         // matmul.cc
std::vector<OpRecord> normalization_ops();  // normalization.cc
std::vector<OpRecord> reduce_ops();         // reduce.cc
std::vector<OpRecord> indexing_ops();       // indexing.cc
std::vector<OpRecord> movement_ops();       // movement.cc
std::vector<OpRecord> view_ops();           // views.cc
std::vector<OpRecord> shape_ops();          // shape.cc
std::vector<OpRecord> attention_ops();      // attention.cc
std::vector<OpRecord> quantized_ops();      // quantized.cc: the fixed-point boundary
// quantized.cc: the int8 / int16 lowering per op, and the ops whose float
// lowering is dtype-generic (data movement) and serves both paths.
const std::map<std::string, Lowering>& fixed_point_lowerings();
const std::set<std::string>& dtype_generic_ops();

}  // namespace i2x::codegen::ops
