// Indexing: Gather and GatherElements (out-of-range indices read as zeros and are counted).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "common.h"
#include "i2x/kernels/gather.h"

namespace i2x::codegen::ops {
namespace {

void lower_gather(Graph& g, Node& n) {
  const Tensor& data = input(g, n, 0);
  const Tensor& indices = input(g, n, 1);
  if (indices.dtype != DType::kInt64 && indices.dtype != DType::kInt32)
    fail(n, "indices must be int32/int64");
  const int64_t rank = static_cast<int64_t>(data.shape.size());
  const int64_t axis = normalize_axis(n, n.attr_i("axis", 0), rank);
  const int64_t outer = product(data.shape, 0, static_cast<size_t>(axis));
  const int64_t len = data.shape[static_cast<size_t>(axis)];
  const int64_t inner = product(data.shape, static_cast<size_t>(axis) + 1, data.shape.size());
  const int64_t count = indices.elements();
  Shape out_shape(data.shape.begin(), data.shape.begin() + axis);
  out_shape.insert(out_shape.end(), indices.shape.begin(), indices.shape.end());
  out_shape.insert(out_shape.end(), data.shape.begin() + axis + 1, data.shape.end());
  const DType t = data.dtype;
  const DType ti = indices.dtype;
  output(g, n, 0, t, out_shape);
  n.call.counts_index_errors = true;
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::gather<{}, {}>({}, {}, {}, {}, {}, {}, {})", t1(t), t1(ti),
                       outer, len, inner, in[0], in[1], count, out[0]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      dispatch(ti, [&](auto vi) {
        using T = decltype(v);
        using I = decltype(vi);
        k::gather<T, I>(outer, len, inner, cin<T>(in, 0), cin<I>(in, 1), count, cout_<T>(out, 0));
      });
    });
  };
}

void lower_gather_elements(Graph& g, Node& n) {
  const Tensor& data = input(g, n, 0);
  const Tensor& indices = input(g, n, 1);
  if (indices.dtype != DType::kInt64 && indices.dtype != DType::kInt32)
    fail(n, "indices must be int32/int64");
  const int64_t rank = static_cast<int64_t>(data.shape.size());
  if (static_cast<int64_t>(indices.shape.size()) != rank)
    fail(n, "indices and data differ in rank");
  const int64_t axis = normalize_axis(n, n.attr_i("axis", 0), rank);
  Shape data_strides = contiguous_strides(data.shape);
  const int64_t axis_stride = data_strides[static_cast<size_t>(axis)];
  data_strides[static_cast<size_t>(axis)] = 0;
  for (int64_t d = 0; d < rank; ++d) {
    if (d != axis && indices.shape[static_cast<size_t>(d)] > data.shape[static_cast<size_t>(d)]) {
      fail(n, "indices exceed data along a non-gathered axis");
    }
  }
  const auto walk = make_walk(n, indices.shape, {data_strides, contiguous_strides(indices.shape)});
  const int64_t extent = data.shape[static_cast<size_t>(axis)];
  const DType t = data.dtype;
  const DType ti = indices.dtype;
  output(g, n, 0, t, indices.shape);
  n.call.counts_index_errors = true;
  n.call.emit = [=](const Strings& in, const Strings& out) {
    return fmt::format("i2x::kernels::gather_elements<{}, {}>({}, {}, {}, {}, {}, {})", t1(t),
                       t1(ti), walk_literal(walk), extent, axis_stride, in[0], in[1], out[0]);
  };
  n.call.host = [=](const Ins& in, const Outs& out) {
    dispatch(t, [&](auto v) {
      dispatch(ti, [&](auto vi) {
        using T = decltype(v);
        using I = decltype(vi);
        k::gather_elements<T, I>(walk, extent, axis_stride, cin<T>(in, 0), cin<I>(in, 1),
                                 cout_<T>(out, 0));
      });
    });
  };
}

}  // namespace

std::vector<OpRecord> indexing_ops() {
  return {
      {.name = "Gather",
       .lowerings = float_path(lower_gather),
       .attributes = {"axis"},
       .headers = {"gather"},
       .runtime_inputs = reads_all_inputs()},
      {.name = "GatherElements",
       .lowerings = float_path(lower_gather_elements),
       .attributes = {"axis"},
       .headers = {"gather"},
       .runtime_inputs = reads_all_inputs()},
  };
}

}  // namespace i2x::codegen::ops
