// The fixed-point path (issue 19): the parameter file and quantize_graph().
#include "i2x/codegen/quantize.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "i2x/codegen/ops.h"
#include "i2x/codegen/passes.h"

namespace i2x::codegen {
namespace {

DType storage_of(const std::string& dtype) {
  if (dtype == "int8") return DType::kInt8;
  if (dtype == "int16") return DType::kInt16;
  if (dtype == "int32") return DType::kInt32;
  return DType::kUndefined;
}

void set_q(Tensor& t, DType storage, double scale) {
  t.quant.storage = storage;
  t.quant.scale = {static_cast<float>(scale)};
}

bool has_q(const Tensor& t) { return t.quant.storage != DType::kUndefined; }

constexpr const char* kInt8WeightSuffix = "/int8";

// A float constant B of MatMul / Gemm as int8 [K, N], one scale per output
// column j: max |B[:, j]| / 127 (quant/scheme.py's weight_scales), codes
// round-half-even(w / scale) (numpy's rint, as the calibration's fake quant),
// or the calibration's own codes (w.quant.codes, quant.gptq) at those scales.
int int8_weight(Graph& g, int id, bool transposed, std::map<std::pair<int, bool>, int>& cache) {
  if (auto it = cache.find({id, transposed}); it != cache.end()) return it->second;
  const Tensor& w = g.at(id);
  if (w.shape.size() != 2 || w.dtype != DType::kFloat)
    throw GenerationError("weight '" + w.name + "' is not a float matrix");
  const int64_t rows = transposed ? w.shape[1] : w.shape[0];  // K
  const int64_t cols = transposed ? w.shape[0] : w.shape[1];  // N
  const std::vector<double> v = w.reals();
  auto at = [&](int64_t k, int64_t j) {
    return v[static_cast<size_t>(transposed ? j * rows + k : k * cols + j)];
  };
  Tensor q;
  q.name = w.name + kInt8WeightSuffix;
  q.dtype = DType::kInt8;
  q.shape = {rows, cols};
  q.shape_known = true;
  q.kind = TensorKind::kConstant;
  q.data.resize(static_cast<size_t>(rows * cols));
  q.quant.axis = 1;
  q.quant.storage = DType::kInt8;
  const std::vector<int8_t>& given = w.quant.codes;
  if (!given.empty() && (static_cast<int64_t>(given.size()) != rows * cols ||
                         static_cast<int64_t>(w.quant.code_scales.size()) != cols)) {
    throw GenerationError(fmt::format(
        "weight '{}': {} calibrated codes and {} scales for a [{}, {}] weight with {} output "
        "channels (calibrate again: python3 -m quant.calibrate)",
        w.name, given.size(), w.quant.code_scales.size(), rows, cols, cols));
  }
  for (int64_t j = 0; j < cols; ++j) {
    double absmax = 0.0;
    for (int64_t k = 0; k < rows; ++k) absmax = std::max(absmax, std::fabs(at(k, j)));
    const double scale = absmax > 0.0 ? absmax / 127.0 : 1.0;
    const float fs = static_cast<float>(scale);
    if (!given.empty() && w.quant.code_scales[static_cast<size_t>(j)] != fs) {
      throw GenerationError(fmt::format(
          "weight '{}': its calibrated codes are at scale {} in column {}, the weight's is {} "
          "(calibrate again: python3 -m quant.calibrate)",
          w.name, w.quant.code_scales[static_cast<size_t>(j)], j, fs));
    }
    q.quant.scale.push_back(fs);
    for (int64_t k = 0; k < rows; ++k) {
      const size_t src = static_cast<size_t>(transposed ? j * rows + k : k * cols + j);
      const double code = given.empty() ? std::nearbyint(v[src] / static_cast<double>(fs))
                                        : static_cast<double>(given[src]);
      q.data[static_cast<size_t>(k * cols + j)] =
          static_cast<uint8_t>(static_cast<int8_t>(std::clamp(code, -127.0, 127.0)));
    }
  }
  const int qid = g.add_tensor(std::move(q));
  cache[{id, transposed}] = qid;
  return qid;
}

// A float constant operand of Add / Sub / Mul (or the reciprocal of a Div's):
// int16 codes at scale max |c| / 32767.
int int16_constant(Graph& g, int id, bool reciprocal) {
  const Tensor& c = g.at(id);
  std::vector<double> v = c.reals();
  if (reciprocal) {
    for (double& x : v) {
      if (x == 0.0) throw GenerationError("division by a zero constant '" + c.name + "'");
      x = 1.0 / x;
    }
  }
  double absmax = 0.0;
  for (double x : v) absmax = std::max(absmax, std::fabs(x));
  const double scale = absmax > 0.0 ? absmax / 32767.0 : 1.0;
  Tensor q;
  q.name = c.name + (reciprocal ? "/reciprocal_int16" : "/int16");
  q.dtype = DType::kInt16;
  q.shape = c.shape;
  q.shape_known = true;
  q.kind = TensorKind::kConstant;
  q.data.resize(v.size() * 2);
  const float fs = static_cast<float>(scale);
  for (size_t i = 0; i < v.size(); ++i) {
    const auto code = static_cast<int16_t>(
        std::clamp(std::nearbyint(v[i] / static_cast<double>(fs)), -32767.0, 32767.0));
    std::memcpy(q.data.data() + 2 * i, &code, 2);
  }
  set_q(q, DType::kInt16, static_cast<double>(fs));
  return g.add_tensor(std::move(q));
}

// A float constant of 0s and 1s (the exporter's ones_like beside a mask) as
// uint8 0/1 at scale 1: a mask times it stays an exact mask. -1 otherwise.
int uint8_mask_constant(Graph& g, int id) {
  const Tensor& c = g.at(id);
  const std::vector<double> v = c.reals();
  for (double x : v) {
    if (x != 0.0 && x != 1.0) return -1;
  }
  Tensor q;
  q.name = c.name + "/uint8";
  q.dtype = DType::kUint8;
  q.shape = c.shape;
  q.shape_known = true;
  q.kind = TensorKind::kConstant;
  q.sized = c.sized;
  q.data.resize(v.size());
  for (size_t i = 0; i < v.size(); ++i) q.data[i] = v[i] != 0.0 ? 1 : 0;
  set_q(q, DType::kUint8, 1.0);
  return g.add_tensor(std::move(q));
}

bool is_view_op(const std::string& op) {
  static const std::set<std::string> v = {
      "Reshape", "Flatten", "Squeeze",   "Unsqueeze", "Identity", "Transpose",     "Slice",
      "Gather",  "TopK",    "ReduceMax", "Clip",      "Expand",   "GatherElements"};
  return v.count(op) != 0;
}

class Quantizer {
 public:
  Quantizer(Graph& g, const QuantFile& q, QuantizeStats* stats) : g_(g), q_(q), stats_(stats) {}

  void run() {
    for (const Tensor& t : g_.tensors) float_outputs_.push_back(t.dtype == DType::kFloat);
    assign_from_file();
    std::vector<Node> nodes = std::move(g_.nodes);
    g_.nodes.clear();
    boundary_inputs(nodes);
    for (Node& n : nodes) lower(n);
    boundary_outputs();
    check_codes_used();
    stats_->fused_activations = ops::fuse_q_layer_norm_activations(g_);
    PassStats dead;
    eliminate_dead_nodes(g_, &dead);
    // The boundary quantizations of the cycle's inputs came first.
    schedule_init_first(g_);
    // The exporter's additive mask bias (mask - 1) * c has no uint8 value
    // ((mask - 1) is negative): only the fused attention may read it, as its
    // 0/1 mask (fuse_attention.cc's mask_of_bias), and it must be dead now.
    for (const Node& n : g_.nodes) {
      if ((n.op == "Sub" || n.op == "Add") && !n.outputs.empty() && n.outputs[0] >= 0 &&
          g_.at(n.outputs[0]).dtype == DType::kUint8)
        throw GenerationError("fixed point: node '" + n.name +
                              "': a mask difference (mask - 1) is read outside a fused attention");
    }
    for (const Node& n : g_.nodes) {
      std::string types;
      for (int id : n.outputs) {
        if (id >= 0) types += (types.empty() ? "" : ", ") + dtype_name(g_.at(id).dtype);
      }
      stats_->lines.push_back(
          fmt::format("{} ({}{}): {}", n.name, n.op, n.in_init ? ", init" : "", types));
    }
  }

 private:
  // Every weight the file gives codes for became an int8 weight with them
  // (itself, or a weight of the same values and codes a pass merged it
  // into): a code left unused means the graph is not the one the calibration
  // ran, or a pass folded the weight into another constant.
  void check_codes_used() const {
    std::vector<const Tensor*> used;
    for (const Tensor& t : g_.tensors) {
      if (!t.quant.codes.empty() && g_.find(t.name + kInt8WeightSuffix) >= 0) used.push_back(&t);
    }
    for (const Tensor& t : g_.tensors) {
      if (t.quant.codes.empty()) continue;
      const bool merged = std::any_of(used.begin(), used.end(), [&](const Tensor* u) {
        return u->data == t.data && u->quant.codes == t.quant.codes;
      });
      if (!merged)
        throw GenerationError(fmt::format(
            "{}: weight '{}' has calibrated codes, but no MatMul / Gemm of the graph reads it as "
            "its weight",
            q_.path, t.name));
    }
  }

  void assign_from_file() {
    for (Tensor& t : g_.tensors) {
      auto it = q_.tensors.find(t.name);
      if (it == q_.tensors.end() || t.is_constant()) continue;
      const QuantEntry& e = it->second;
      if ((e.kind == "activation" || e.kind == "view") && !e.scales.empty()) {
        set_q(t, storage_of(e.dtype), e.scales[0]);
      } else if (e.kind == "mask") {
        set_q(t, DType::kUint8, 1.0);
      }
    }
  }

  // Float graph inputs: activations quantized with their scale, masks to
  // uint8 0/1; inputs read only through Slices (quant's `boundary`, the
  // pose) stay float and each Slice's output is quantized (lower()).
  void boundary_inputs(std::vector<Node>& nodes) {
    for (int id : g_.inputs) {
      Tensor& t = g_.at(id);
      if (t.dtype != DType::kFloat) continue;
      auto it = q_.tensors.find(t.name);
      const std::string kind = it == q_.tensors.end() ? "" : it->second.kind;
      if (kind == "boundary") continue;
      if (kind != "mask" && !has_q(t))
        throw GenerationError("fixed point: input '" + t.name + "' has no quantization parameters");
      Tensor qt;
      qt.name = t.name + "/q";
      qt.quant = t.quant;
      if (kind == "mask") set_q(qt, DType::kUint8, 1.0);
      const bool is_static = t.kind == TensorKind::kStaticInput;
      t.quant = QuantParams{};
      const int qid = g_.add_tensor(std::move(qt));
      for (Node& n : nodes) {
        for (int& i : n.inputs) i = i == id ? qid : i;
      }
      Node b;
      b.name = g_.at(id).name + "/quantize";
      b.op = "I2xQuantize";
      b.inputs = {id};
      b.outputs = {qid};
      b.in_init = is_static;
      lower_node(g_, b);
      g_.nodes.push_back(std::move(b));
      kind == "mask" ? ++stats_->masks : ++stats_->quantized_inputs;
    }
  }

  void boundary_outputs() {
    for (int& id : g_.outputs) {
      if (!float_outputs_.at(static_cast<size_t>(id)) || g_.at(id).dtype == DType::kFloat) continue;
      // The producer writes a new integer tensor; the output is its dequantized copy.
      Tensor qt = g_.at(id);
      qt.name += "/q";
      const int qid = g_.add_tensor(std::move(qt));
      for (Node& n : g_.nodes) {
        for (int& o : n.outputs) o = o == id ? qid : o;
        for (int& i : n.inputs) i = i == id ? qid : i;
      }
      Node d;
      d.name = g_.at(id).name + "/dequantize";
      d.op = "I2xDequantize";
      d.inputs = {qid};
      d.outputs = {id};
      g_.at(id).quant = QuantParams{};
      lower_node(g_, d);
      g_.nodes.push_back(std::move(d));
      ++stats_->dequantized_outputs;
    }
  }

  void convert_operands(Node& n) {
    if ((n.op == "MatMul" || n.op == "Gemm" || n.op == "I2xMatMul") && n.inputs.size() >= 2 &&
        g_.at(n.inputs[1]).is_constant() && g_.at(n.inputs[1]).dtype == DType::kFloat) {
      const bool t = n.op == "Gemm" && n.attr_i("transB", 0) != 0;
      n.inputs[1] = int8_weight(g_, n.inputs[1], t, weights_);
      if (n.has("transB")) n.attributes["transB"].i = 0;
    }
    if (n.op == "Add" || n.op == "Sub" || n.op == "Mul" || n.op == "Div") {
      for (size_t i = 0; i < n.inputs.size(); ++i) {
        const Tensor& c = g_.at(n.inputs[i]);
        if (!c.is_constant() || c.dtype != DType::kFloat) continue;
        const bool recip = n.op == "Div" && i == 1;
        const int other = n.inputs.size() == 2 ? n.inputs[1 - i] : -1;
        if (n.op == "Mul" && other >= 0 && g_.at(other).dtype == DType::kUint8) {
          const int m = uint8_mask_constant(g_, n.inputs[i]);
          if (m >= 0) {
            n.inputs[i] = m;
            continue;
          }
        }
        n.inputs[i] = int16_constant(g_, n.inputs[i], recip);
        if (recip) n.op = "Mul";
      }
    }
  }

  // The output's storage and scale where the file has none to give.
  void derive_output(Node& n) {
    if (n.outputs.empty() || n.outputs[0] < 0) return;
    Tensor& o = g_.at(n.outputs[0]);
    const Tensor* a = n.inputs.empty() || n.inputs[0] < 0 ? nullptr : &g_.at(n.inputs[0]);
    auto entry = q_.tensors.find(o.name);
    const std::string kind = entry == q_.tensors.end() ? "" : entry->second.kind;
    if (is_view_op(n.op) && a != nullptr && has_q(*a)) {
      o.quant.storage = a->dtype;  // views share their source's codes
      o.quant.scale = a->quant.scale;
      return;
    }
    if (n.op == "ReduceSum" && a != nullptr) {
      o.quant.storage = DType::kInt32;  // exact sums
      o.quant.scale = a->quant.scale;
      return;
    }
    if (n.op == "Softmax" || n.op == "Sin") {
      set_q(o, DType::kInt16, 1.0 / 32767.0);
      return;
    }
    if (n.op == "Mul" && (kind == "accumulator" || kind == "mask" || kind == "view" || !has_q(o))) {
      const Tensor& b = g_.at(n.inputs[1]);
      const bool a_mask = a->dtype == DType::kUint8;
      const bool b_mask = b.dtype == DType::kUint8;
      if (kind == "accumulator") {
        set_q(o, DType::kInt32, static_cast<double>(a->quant.scale[0]) * b.quant.scale[0]);
      } else if (a_mask && b_mask) {
        set_q(o, DType::kUint8, 1.0);
      } else if (a_mask || b_mask) {  // a 0/1 select: the other operand's codes
        const Tensor& x = a_mask ? b : *a;
        o.quant.storage = x.dtype;
        o.quant.scale = x.quant.scale;
      }
      return;
    }
    if (has_q(o)) return;
    // The factoring pass's (A + B) W stands for A W + B W, and the swapped
    // product X^T C^T for C X transposed (rewrite_matmul.cc): that tensor's parameters.
    size_t cut = o.name.find("/factored");
    if (cut == std::string::npos) cut = o.name.find("/swapped");
    if (cut != std::string::npos) {
      auto base = q_.tensors.find(o.name.substr(0, cut));
      if (base != q_.tensors.end() && !base->second.scales.empty() &&
          (base->second.kind == "activation" || base->second.kind == "view")) {
        set_q(o, storage_of(base->second.dtype), base->second.scales[0]);
        return;
      }
    }
    if ((n.op == "MatMul" || n.op == "I2xMatMul") && a != nullptr && has_q(*a) &&
        n.inputs.size() >= 2 && g_.at(n.inputs[1]).dtype == DType::kInt8) {
      // An int32 product the file calls an accumulator whose bias Add a fusion
      // absorbed (the attention's values + bias): int16 at the bound
      // max_j sum_k |w[k, j]| * s_w[j] * max|a| (it cannot saturate).
      const Tensor& w = g_.at(n.inputs[1]);
      const int64_t rows = w.shape[0];
      const int64_t cols = w.shape[1];
      double bound = 0.0;
      for (int64_t j = 0; j < cols; ++j) {
        double sum = 0.0;
        for (int64_t k = 0; k < rows; ++k)
          sum += std::abs(static_cast<int8_t>(w.data[static_cast<size_t>(k * cols + j)]));
        bound = std::max(bound, sum * static_cast<double>(w.quant.scale[static_cast<size_t>(j)]));
      }
      const double amax = a->dtype == DType::kInt16 ? 32767.0 : 127.0;
      set_q(o, DType::kInt16, std::max(bound * amax * a->quant.scale[0] / 32767.0, 1e-30));
      ++stats_->bounded_products;
      return;
    }
    if (n.op == "Add" && a != nullptr && has_q(*a) && has_q(g_.at(n.inputs[1]))) {
      // A pass-made sum (the factored keys + edges): int16 wide enough for both.
      set_q(o, DType::kInt16,
            static_cast<double>(a->quant.scale[0]) + g_.at(n.inputs[1]).quant.scale[0]);
      return;
    }
    if (n.op == "Cast" && a != nullptr) {
      o.quant.storage = static_cast<DType>(n.attr_i("to", 0));
      o.quant.scale = a->quant.scale;
    }
  }

  void lower(Node& n) {
    // Sums (mask counts, the masked sum of the agents' probabilities): widened
    // to int32 first, so they are exact (a count may pass 255).
    const DType sum_of = n.op == "ReduceSum" ? g_.at(n.inputs[0]).dtype : DType::kUndefined;
    if (sum_of == DType::kUint8 || sum_of == DType::kInt8 || sum_of == DType::kInt16) {
      Tensor wide = g_.at(n.inputs[0]);
      wide.name += "/int32";
      wide.dtype = DType::kInt32;
      wide.kind = TensorKind::kIntermediate;
      wide.quant.storage = DType::kInt32;
      const int wid = g_.add_tensor(std::move(wide));
      Node c;
      c.name = n.name + "/widen";
      c.op = "Cast";
      c.inputs = {n.inputs[0]};
      c.outputs = {wid};
      c.in_init = n.in_init;
      c.attributes["to"].i = static_cast<int64_t>(DType::kInt32);
      lower_node(g_, c);
      g_.nodes.push_back(std::move(c));
      n.inputs[0] = wid;
    }
    convert_operands(n);
    derive_output(n);
    if (n.lower_fixed) {
      n.lower_fixed(g_, n);
    } else {
      bool any_q = false;
      for (int id : n.outputs) any_q = any_q || (id >= 0 && has_q(g_.at(id)));
      if (!any_q) {  // float (the pose's slices), integer indices: the float lowering
        lower_node(g_, n);
        g_.nodes.push_back(std::move(n));
        return;
      }
      lower_node(g_, n);
    }
    // A float result that should be integer (a Slice of the pose): quantize it.
    const int out = n.outputs[0];
    Tensor& o = g_.at(out);
    if (o.dtype == DType::kFloat && has_q(o)) {
      Tensor f = o;
      f.name += "/float";
      f.quant = QuantParams{};
      const int fid = g_.add_tensor(std::move(f));
      n.outputs[0] = fid;
      Node b;
      b.name = n.name + "/quantize";
      b.op = "I2xQuantize";
      b.inputs = {fid};
      b.outputs = {out};
      b.in_init = n.in_init;
      g_.nodes.push_back(std::move(n));
      lower_node(g_, b);
      g_.nodes.push_back(std::move(b));
      ++stats_->quantized_inputs;
      return;
    }
    g_.nodes.push_back(std::move(n));
  }

  Graph& g_;
  const QuantFile& q_;
  QuantizeStats* stats_;
  std::vector<bool> float_outputs_;
  std::map<std::pair<int, bool>, int> weights_;
};

// RFC 4648 base64 (padded, no line breaks) as int8 weight codes in
// [-127, 127]; GenerationError naming the tensor otherwise.
std::vector<int8_t> decode_weight_codes(const std::string& text, const std::string& where) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  if (text.size() % 4 != 0) throw GenerationError(where + ": weight codes are not base64 text");
  std::vector<int8_t> out;
  out.reserve(text.size() / 4 * 3);
  for (size_t i = 0; i < text.size(); i += 4) {
    const bool last = i + 4 == text.size();
    const int pad = last ? (text[i + 3] == '=') + (text[i + 2] == '=' && text[i + 3] == '=') : 0;
    uint32_t bits = 0;
    for (size_t k = 0; k < 4; ++k) {
      const int d = k >= 4 - static_cast<size_t>(pad) ? 0 : value(text[i + k]);
      if (d < 0) throw GenerationError(where + ": weight codes are not base64 text");
      bits = bits << 6 | static_cast<uint32_t>(d);
    }
    for (int k = 0; k < 3 - pad; ++k)
      out.push_back(static_cast<int8_t>(static_cast<uint8_t>(bits >> (16 - 8 * k))));
  }
  if (std::find(out.begin(), out.end(), int8_t{-128}) != out.end())
    throw GenerationError(where + ": a weight code is -128 (codes are in [-127, 127])");
  return out;
}

}  // namespace

QuantFile load_quant_params(const std::string& path, const std::string& onnx_path,
                            const std::string& onnx_sha256) {
  std::ifstream in(path);
  if (!in) throw GenerationError("cannot read the quantization parameters " + path);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw GenerationError(fmt::format("quantization parameters {}: {}", path, e.what()));
  }
  if (j.value("format", "") != "i2x-quant-params/1")
    throw GenerationError(path +
                          ": not a quantization-parameter file of format i2x-quant-params/1");
  const std::string want = j.value("onnx_sha256", "");
  if (want != onnx_sha256) {
    throw GenerationError(fmt::format(
        "quantization parameters {} do not match {}: their onnx_sha256 is {}, the ONNX file's "
        "SHA-256 is {} (calibrate again: python3 -m quant.calibrate)",
        path, onnx_path, want, onnx_sha256));
  }
  QuantFile q;
  q.path = path;
  for (const auto& [name, e] : j.at("tensors").items()) {
    QuantEntry entry;
    entry.kind = e.value("kind", "");
    entry.dtype = e.value("dtype", "");
    entry.same_as = e.value("same_as", "");
    if (e.contains("scales")) {
      for (const auto& s : e.at("scales")) entry.scales.push_back(s.get<double>());
    } else if (e.contains("scale")) {
      entry.scales.push_back(e.at("scale").get<double>());
    }
    if (e.contains("codes")) {
      const std::string where = path + ": tensor '" + name + "'";
      if (!e.at("codes").is_string()) throw GenerationError(where + ": weight codes are not text");
      entry.codes = decode_weight_codes(e.at("codes").get<std::string>(), where);
    }
    q.tensors[name] = std::move(entry);
  }
  return q;
}

void attach_weight_codes(Graph& g, const QuantFile& q) {
  for (const auto& [name, e] : q.tensors) {
    if (e.kind != "weight" || e.codes.empty()) continue;
    // A weight may still be a node's output here (an exporter's Identity or
    // Constant): it becomes a constant in the passes' folding, codes kept.
    const int id = g.find(name);
    if (id < 0)
      throw GenerationError(fmt::format(
          "{}: weight '{}' has calibrated codes, but the graph has no tensor of that name", q.path,
          name));
    Tensor& t = g.at(id);
    const bool fits = t.dtype == DType::kFloat && t.shape.size() == 2 &&
                      static_cast<int64_t>(e.codes.size()) == t.elements() &&
                      (static_cast<int64_t>(e.scales.size()) == t.shape[0] ||
                       static_cast<int64_t>(e.scales.size()) == t.shape[1]);
    if (t.shape_known && !fits) {
      throw GenerationError(
          fmt::format("{}: weight '{}': {} codes and {} scales do not fit its shape [{}]", q.path,
                      t.name, e.codes.size(), e.scales.size(), fmt::join(t.shape, ", ")));
    }
    t.quant.codes = e.codes;
    t.quant.code_scales.assign(e.scales.begin(), e.scales.end());
  }
}

int quantize_weight_int8(Graph& g, int id, bool transposed) {
  std::map<std::pair<int, bool>, int> cache;
  return int8_weight(g, id, transposed, cache);
}

int quantize_constant_int16(Graph& g, int id) { return int16_constant(g, id, false); }

void quantize_graph(Graph& g, const QuantFile& q, QuantizeStats* stats) {
  Quantizer(g, q, stats).run();
}

}  // namespace i2x::codegen
