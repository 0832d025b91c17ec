#include "i2x/codegen/emit.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <set>

#include "i2x/codegen/ops.h"

namespace i2x::codegen {
namespace {

const std::set<std::string>& reserved() {
  static const std::set<std::string> words = {
      "and",    "or",       "not",      "xor",      "bool",      "int",    "float",     "double",
      "char",   "auto",     "class",    "struct",   "new",       "delete", "default",   "case",
      "switch", "for",      "while",    "do",       "if",        "else",   "return",    "const",
      "static", "this",     "template", "typename", "union",     "using",  "namespace", "operator",
      "in",     "out",      "init",     "run",      "long",      "short",  "signed",    "unsigned",
      "void",   "register", "private",  "public",   "protected", "friend", "virtual",   "inline",
      "export", "module",   "import",   "concept",  "requires",  "true",   "false",     "nullptr",
      "bitand", "bitor",    "compl",    "not_eq",   "or_eq",     "and_eq", "xor_eq",    "asm",
      "goto",   "try",      "catch",    "throw",    "typeid",    "sizeof", "alignas",   "alignof"};
  return words;
}

// Constants grouped by dtype into one aligned array each; offsets in elements.
struct ConstantPool {
  std::map<DType, std::vector<uint8_t>> bytes;
  std::map<int, int64_t> offset;  // tensor id -> element offset
};

std::string array_name(DType t) { return "kConst_" + dtype_name(t); }
std::string sized_array_name(DType t) { return "kSizedConst_" + dtype_name(t); }

// A pool part no call reads (the fixed model keeps float constants only
// generation read) is marked [[maybe_unused]], or clang's
// -Wunused-const-variable stops the build; a part that is read is left as is.
template <class Pool>
void mark_unread_pool_parts(const Pool& pool, std::string* source) {
  for (const auto& entry : pool.bytes) {
    const std::string name = array_name(entry.first);
    const size_t definition = source->find(name);
    if (definition == std::string::npos) continue;
    if (source->find(name, definition + name.size()) != std::string::npos) continue;
    const size_t line = source->rfind('\n', definition);
    source->insert(line == std::string::npos ? 0 : line + 1, "[[maybe_unused]] ");
  }
}

std::string element_literal(DType t, const uint8_t* p) {
  return dispatch(t, [&](auto v) -> std::string {
    using T = decltype(v);
    T value;
    std::memcpy(&value, p, sizeof(T));
    if constexpr (std::is_same_v<T, bool>) {
      return value ? "true" : "false";
    } else if constexpr (std::is_floating_point_v<T>) {
      if (value != value) return "std::numeric_limits<" + dtype_cpp_type(t) + ">::quiet_NaN()";
      if (value == std::numeric_limits<T>::infinity())
        return "std::numeric_limits<" + dtype_cpp_type(t) + ">::infinity()";
      if (value == -std::numeric_limits<T>::infinity())
        return "-std::numeric_limits<" + dtype_cpp_type(t) + ">::infinity()";
      return fmt::format("{:a}{}", static_cast<double>(value), std::is_same_v<T, float> ? "f" : "");
    } else if constexpr (std::is_signed_v<T>) {
      if (value == std::numeric_limits<T>::lowest())
        return "std::numeric_limits<" + dtype_cpp_type(t) + ">::lowest()";
      return fmt::format("{}", static_cast<long long>(value));
    } else {
      return fmt::format("{}u", static_cast<unsigned long long>(value));
    }
  });
}

std::string escape_string(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out;
}

const OpRecord& op_record(const Node& n) {
  const OpRecord* r = find_op(n.op);
  if (r == nullptr) throw GenerationError("node '" + n.name + "': no record for op " + n.op);
  return *r;
}

}  // namespace

std::string identifier(const std::string& name) {
  std::string id;
  for (char c : name) id += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  if (id.empty() || std::isdigit(static_cast<unsigned char>(id[0]))) id = "t_" + id;
  if (reserved().count(id) != 0) id += '_';
  return id;
}

EmittedModel emit_model(const Graph& g, const MemoryPlan& plan, const PassStats& stats,
                        const EmitOptions& o) {
  // Field names for inputs and outputs, unique within the model.
  std::vector<std::string> field(g.tensors.size());
  std::set<std::string> taken;
  auto name_field = [&](int id) {
    std::string base = identifier(g.at(id).name);
    std::string n = base;
    for (int i = 2; taken.count(n) != 0; ++i) n = fmt::format("{}_{}", base, i);
    taken.insert(n);
    field[static_cast<size_t>(id)] = n;
  };
  for (int id : g.inputs) name_field(id);
  std::vector<std::string> output_field;
  for (int id : g.outputs) {
    std::string base = identifier(g.at(id).name);
    std::string n = base;
    for (int i = 2; taken.count(n) != 0; ++i) n = fmt::format("{}_{}", base, i);
    taken.insert(n);
    output_field.push_back(n);
  }

  // Constants that remaining nodes or outputs read.
  // Constants that depend on a re-set size (--dim) go to their own pool of
  // text arrays, so the weights pool is the same for every size of a model.
  ConstantPool pool;
  ConstantPool sized_pool;
  auto add_constant = [&](int id) {
    const int owner = plan.owner[static_cast<size_t>(id)];
    if (plan.storage[static_cast<size_t>(id)] != Storage::kConstant ||
        pool.offset.count(owner) != 0 || sized_pool.offset.count(owner) != 0)
      return;
    const Tensor& t = g.at(owner);
    if (t.data.empty()) return;  // an empty tensor: nothing is ever read
    ConstantPool& into = t.sized ? sized_pool : pool;
    auto& bytes = into.bytes[t.dtype];
    const size_t size = dtype_size(t.dtype);
    // 64-byte aligned starts so vector loads of a weight never split a line.
    while ((bytes.size() % 64) != 0) bytes.insert(bytes.end(), size, 0);
    into.offset[owner] = static_cast<int64_t>(bytes.size() / size);
    bytes.insert(bytes.end(), t.data.begin(), t.data.end());
  };
  // Only what a kernel call reads at run time (its op record says which
  // inputs): a shape operand (a Reshape's target, a Slice's bounds) went into
  // the call's parameters at generation time.
  for (const Node& n : g.nodes) {
    if (n.call.alias) continue;  // a view: no code
    const RuntimeInputs& reads = op_record(n).runtime_inputs;
    for (size_t k = 0; k < n.inputs.size(); ++k) {
      if (n.inputs[k] >= 0 && reads.reads(k)) add_constant(n.inputs[k]);
    }
  }
  for (int id : g.outputs) add_constant(id);
  int64_t weight_bytes = 0;
  for (const auto* p : {&pool, &sized_pool}) {
    for (const auto& [dtype, bytes] : p->bytes) weight_bytes += static_cast<int64_t>(bytes.size());
  }

  // The pointer expression of tensor id, typed.
  auto pointer = [&](int id, bool writable) -> std::string {
    if (id < 0) return "nullptr";
    const Tensor& t = g.at(id);
    const std::string type = dtype_cpp_type(t.dtype);
    const int owner = plan.owner[static_cast<size_t>(id)];
    switch (plan.storage[static_cast<size_t>(id)]) {
      case Storage::kConstant:
        if (sized_pool.offset.count(owner) != 0) {
          return fmt::format("reinterpret_cast<const {}*>({} + {})", type,
                             sized_array_name(g.at(owner).dtype), sized_pool.offset.at(owner));
        }
        if (pool.offset.count(owner) == 0)
          return fmt::format("static_cast<const {}*>(nullptr)", type);
        return fmt::format("reinterpret_cast<const {}*>({} + {})", type,
                           array_name(g.at(owner).dtype), pool.offset.at(owner));
      case Storage::kInput:
        return fmt::format("reinterpret_cast<const {}*>(in.{})", type,
                           field[static_cast<size_t>(owner)]);
      case Storage::kArena: {
        const Buffer& b =
            plan.buffers[static_cast<size_t>(plan.buffer_of[static_cast<size_t>(owner)])];
        return fmt::format("reinterpret_cast<{}{}*>({} + {})", writable ? "" : "const ", type,
                           b.persistent ? "persistent_" : "scratch", b.offset);
      }
      case Storage::kNone:
        break;
    }
    throw GenerationError("tensor '" + t.name + "' has no storage");
  };

  auto tensor_comment = [&](const Tensor& t) {
    return fmt::format("{} {}{}", dtype_name(t.dtype), shape_string(t.shape),
                       t.meaning.empty() ? "" : ": " + t.meaning);
  };

  std::string h;
  h += fmt::format("// Generated by i2x-codegen from graph '{}' (opset {}); do not edit.\n", g.name,
                   g.opset);
  h += fmt::format(
      "// {} kernel calls ({} in init()), {} nodes folded, {} fused, {} merged, {} dead removed.\n",
      g.nodes.size(), stats.hoisted, stats.folded, stats.fused, stats.merged, stats.removed);
  h += fmt::format(
      "// Arena: {} bytes planned ({} persistent + {} scratch), {} bytes peak live (lower bound), "
      "{} buffers, {} in place.\n",
      plan.arena_bytes, plan.persistent_bytes, plan.scratch_bytes, plan.peak_live_bytes,
      plan.buffers.size(), plan.in_place);
  h += "#pragma once\n\n#include <cstddef>\n#include <cstdint>\n\n";
  h += fmt::format("namespace {} {{\n\n", o.name_space);
  h += fmt::format("class {} {{\n public:\n", o.class_name);
  for (const auto& [name, value] : g.sizes) {
    h += fmt::format("  static constexpr std::int64_t k{} = {};\n", identifier(name), value);
  }
  auto size_constants = [&](int id, const std::string& f) {
    const Tensor& t = g.at(id);
    h += fmt::format("  // {}: {}\n", f, tensor_comment(t));
    h += fmt::format("  static constexpr std::size_t k_{}_elements = {};\n", f, t.elements());
  };
  for (int id : g.inputs) size_constants(id, field[static_cast<size_t>(id)]);
  for (size_t i = 0; i < g.outputs.size(); ++i) size_constants(g.outputs[i], output_field[i]);
  h += "\n  // Static inputs (the map): read once by init(), which may run again when they "
       "change.\n";
  h += "  struct StaticInputs {\n";
  for (int id : g.inputs) {
    if (g.at(id).kind == TensorKind::kStaticInput) {
      h += fmt::format("    const {}* {} = nullptr;\n", dtype_cpp_type(g.at(id).dtype),
                       field[static_cast<size_t>(id)]);
    }
  }
  h += "  };\n  // Per-cycle inputs, read during run() only.\n  struct Inputs {\n";
  for (int id : g.inputs) {
    if (g.at(id).kind == TensorKind::kInput) {
      h += fmt::format("    const {}* {} = nullptr;\n", dtype_cpp_type(g.at(id).dtype),
                       field[static_cast<size_t>(id)]);
    }
  }
  h += "  };\n  struct Outputs {\n";
  for (size_t i = 0; i < g.outputs.size(); ++i) {
    h += fmt::format("    {}* {} = nullptr;\n", dtype_cpp_type(g.at(g.outputs[i]).dtype),
                     output_field[i]);
  }
  h += "  };\n\n";
  h += "  // Memory: the object holds the persistent part (what init() computes for run());\n"
       "  // init() and run() work in the caller's scratch workspace, which keeps nothing\n"
       "  // from one call to the next: one workspace of the largest kScratchBytes may serve\n"
       "  // every model that never runs at the same time (the sizes of one model).\n";
  h +=
      fmt::format("  static constexpr std::size_t kPersistentBytes = {};\n", plan.persistent_bytes);
  h += fmt::format("  static constexpr std::size_t kScratchBytes = {};\n", plan.scratch_bytes);
  h += "  static constexpr std::size_t kScratchAlignment = 64;\n";
  h += "  static constexpr std::size_t kArenaBytes = kPersistentBytes + kScratchBytes;\n";
  h += fmt::format("  static constexpr std::size_t kPeakLiveBytes = {};\n", plan.peak_live_bytes);
  h += fmt::format("  static constexpr std::size_t kWeightBytes = {};\n", weight_bytes);
  h += fmt::format("  static constexpr std::size_t kKernelCalls = {};\n\n", g.nodes.size());
  h += "  // A scratch workspace of this model alone (a static or member one); callers that\n"
       "  // share one among models allocate max(kScratchBytes) at kScratchAlignment.\n";
  h += "  struct Workspace {\n"
       "    alignas(kScratchAlignment) unsigned char bytes[kScratchBytes > 0 ? kScratchBytes : "
       "1];\n  };\n\n";
  h += "  // Runs the static part of the graph; call before the first run(). `scratch`:\n"
       "  // kScratchBytes at kScratchAlignment, its contents need not survive the call.\n";
  h += "  void init(const StaticInputs& in, unsigned char* scratch);\n";
  h += "  // One cycle. No heap, no exceptions, no locks; every pointer must hold its "
       "k_*_elements,\n  // `scratch` as for init().\n";
  h += "  void run(const Inputs& in, const Outputs& out, unsigned char* scratch);\n";
  h += "  // Indices (Gather, GatherElements) found out of range so far; their slots read as "
       "zeros.\n";
  const bool saturations = std::any_of(g.nodes.begin(), g.nodes.end(),
                                       [](const Node& n) { return n.call.counts_saturations; });
  h += "  std::int64_t index_errors() const { return index_errors_; }\n";
  if (saturations) {
    h += "  // Fixed point: input values (NaN, inf, beyond the calibrated range, masks not 0/1)\n"
         "  // saturated at the boundary so far.\n"
         "  std::int64_t saturated_inputs() const { return saturated_inputs_; }\n";
  }
  if (o.taps) {
    h += "  // Debug taps (i2x-codegen --taps): after every kernel call, each output tensor:\n"
         "  // its graph name, onnx::TensorProto dtype, data, element count and scale\n"
         "  // (real = scale x code for integer codes; 0 for float tensors).\n"
         "  using Tap = void (*)(void* context, const char* tensor, int dtype, const void* data,\n"
         "                       std::size_t elements, double scale);\n"
         "  void set_tap(Tap tap, void* context) {\n    tap_ = tap;\n    tap_context_ = context;\n "
         " }\n";
  }
  h += "\n private:\n";
  if (o.taps) h += "  Tap tap_ = nullptr;\n  void* tap_context_ = nullptr;\n";
  h += "  alignas(64) unsigned char persistent_[kPersistentBytes > 0 ? kPersistentBytes : 1];\n"
       "  std::int64_t index_errors_ = 0;\n";
  if (saturations) h += "  std::int64_t saturated_inputs_ = 0;\n";
  h += "};\n\n";
  h += fmt::format("}}  // namespace {}\n", o.name_space);

  std::string s;
  s += fmt::format("// Generated by i2x-codegen from graph '{}'; do not edit.\n", g.name);
  s += fmt::format("#include \"{}\"\n\n", o.header_include);
  s += "#include <cstring>\n#include <limits>\n\n";
  // The kernel headers of the ops that emit code, from their records.
  std::set<std::string> headers;
  for (const Node& n : g.nodes) {
    if (n.call.alias) continue;
    for (const std::string& k : op_record(n).headers) headers.insert(k);
    for (const std::string& k : n.call.headers) headers.insert(k);
  }
  for (const std::string& k : headers) s += fmt::format("#include \"i2x/kernels/{}.h\"\n", k);
  s += "\n// A per-op timing hook: define both to time each kernel call.\n";
  s += "#ifndef I2X_OP_BEGIN\n#define I2X_OP_BEGIN(index, name, op)\n#endif\n";
  s += "#ifndef I2X_OP_END\n#define I2X_OP_END(index, name, op)\n#endif\n\n";
  s += fmt::format("namespace {} {{\nnamespace {{\n\n", o.name_space);
  int64_t constant_bytes = 0;
  for (const auto& [dtype, bytes] : pool.bytes)
    constant_bytes += static_cast<int64_t>(bytes.size());
  EmittedModel result;
  result.weight_bytes = weight_bytes;
  if (constant_bytes > o.blob_threshold_bytes && !pool.bytes.empty()) {
    if (o.blob_path.empty())
      throw GenerationError("constants exceed the text threshold: give a blob path");
    // One blob, one 64-byte aligned part per dtype, linked in by the
    // assembler. Its symbols and COMDAT group are named by the blob's hash:
    // models generated from the same weights (the sizes of one model) share
    // one copy in a binary, and the source changes (and recompiles) whenever
    // the weights do.
    std::vector<std::pair<DType, size_t>> parts;
    for (const auto& [dtype, bytes] : pool.bytes) {
      while (result.blob.size() % 64 != 0) result.blob.push_back(0);
      parts.emplace_back(dtype, result.blob.size());
      result.blob.insert(result.blob.end(), bytes.begin(), bytes.end());
    }
    uint64_t hash = 1469598103934665603ull;
    for (uint8_t b : result.blob) hash = (hash ^ b) * 1099511628211ull;
    result.blob_hash = fmt::format("{:016x}", hash);
    const std::string group = "i2x_weights_" + result.blob_hash;
    std::string sections;
    for (const auto& [dtype, offset] : parts) {
      const std::string symbol = group + "_" + dtype_name(dtype);
      sections += fmt::format(
          "    \".balign 64\\n.global {0}\\n.hidden {0}\\n{0}:\\n.incbin \\\"{1}\\\", {2}, "
          "{3}\\n\"\n",
          symbol, o.blob_path, offset, pool.bytes.at(dtype).size());
      s += fmt::format("extern \"C\" const {} {}[];\n", dtype_cpp_type(dtype), symbol);
      s += fmt::format("const {}* const {} = {};\n", dtype_cpp_type(dtype), array_name(dtype),
                       symbol);
    }
    s += fmt::format("\n// {} bytes of constants from {} (FNV-1a {}).\n", result.blob.size(),
                     o.blob_path, result.blob_hash);
    s += fmt::format("asm(\"    .section .rodata.{0},\\\"aG\\\",%progbits,{0},comdat\\n\"\n",
                     group) +
         sections + "    \"    .text\\n\");\n\n";
  } else {
    for (const auto& [dtype, bytes] : pool.bytes) {
      const size_t size = dtype_size(dtype);
      const size_t n = bytes.size() / size;
      s += fmt::format("alignas(64) const {} {}[{}] = {{", dtype_cpp_type(dtype), array_name(dtype),
                       n);
      for (size_t i = 0; i < n; ++i) {
        s += (i % 8 == 0) ? "\n    " : " ";
        s += element_literal(dtype, bytes.data() + i * size) + ",";
      }
      s += "\n};\n\n";
    }
  }
  for (const auto& [dtype, bytes] : sized_pool.bytes) {
    const size_t size = dtype_size(dtype);
    const size_t n = bytes.size() / size;
    s += fmt::format("// Constants that follow a size re-set at generation time.\n");
    s += fmt::format("alignas(64) const {} {}[{}] = {{", dtype_cpp_type(dtype),
                     sized_array_name(dtype), n);
    for (size_t i = 0; i < n; ++i) {
      s += (i % 8 == 0) ? "\n    " : " ";
      s += element_literal(dtype, bytes.data() + i * size) + ",";
    }
    s += "\n};\n\n";
  }
  s += "}  // namespace\n\n";

  auto emit_node = [&](size_t index, const Node& n) {
    std::string code;
    auto taps = [&]() {
      std::string t;
      if (!o.taps) return t;
      for (int id : n.outputs) {
        if (id < 0 || plan.storage[static_cast<size_t>(id)] == Storage::kNone) continue;
        const Tensor& x = g.at(id);
        const bool coded = x.dtype != DType::kFloat && x.quant.scale.size() == 1;
        t += fmt::format("  if (tap_ != nullptr) tap_(tap_context_, \"{}\", {}, {}, {}, {});\n",
                         escape_string(x.name), static_cast<int>(x.dtype), pointer(id, false),
                         x.elements(),
                         coded ? fmt::format("{:a}", double{x.quant.scale[0]}) : "0.0");
      }
      return t;
    };
    if (n.call.alias) return taps();  // a view: no code, same bytes
    std::vector<std::string> in;
    std::vector<std::string> out;
    for (int id : n.inputs) in.push_back(id < 0 ? "" : pointer(id, false));
    for (int id : n.outputs) out.push_back(id < 0 ? "" : pointer(id, true));
    std::string call = n.call.emit(in, out);
    if (n.call.counts_index_errors) call = "index_errors_ += " + call + ";";
    if (n.call.counts_saturations) call = "saturated_inputs_ += " + call + ";";
    code += fmt::format("  // {} ({}) -> {}\n", n.name, n.op, tensor_comment(g.at(n.outputs[0])));
    code += fmt::format("  I2X_OP_BEGIN({}, \"{}\", \"{}\");\n", index, n.name, n.op);
    size_t start = 0;
    while (start < call.size()) {
      size_t end = call.find('\n', start);
      if (end == std::string::npos) end = call.size();
      if (end > start) code += "  " + call.substr(start, end - start) + "\n";
      start = end + 1;
    }
    code += fmt::format("  I2X_OP_END({}, \"{}\", \"{}\");\n", index, n.name, n.op);
    return code + taps();
  };

  s += fmt::format("void {}::init(const StaticInputs& in, unsigned char* scratch) {{\n",
                   o.class_name);
  s += "  static_cast<void>(in);\n  static_cast<void>(scratch);\n";
  for (int id : g.inputs) {
    if (g.at(id).kind != TensorKind::kStaticInput) continue;
    s += fmt::format("  std::memcpy({}, in.{}, {});\n", pointer(id, true),
                     field[static_cast<size_t>(id)], g.at(id).bytes());
  }
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    if (g.nodes[i].in_init) s += emit_node(i, g.nodes[i]);
  }
  s += "}\n\n";
  s +=
      fmt::format("void {}::run(const Inputs& in, const Outputs& out, unsigned char* scratch) {{\n",
                  o.class_name);
  s += "  static_cast<void>(in);\n  static_cast<void>(out);\n  static_cast<void>(scratch);\n";
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    if (!g.nodes[i].in_init) s += emit_node(i, g.nodes[i]);
  }
  for (size_t i = 0; i < g.outputs.size(); ++i) {
    const Tensor& t = g.at(g.outputs[i]);
    if (t.bytes() == 0) continue;
    s += fmt::format("  std::memcpy(out.{}, {}, {});\n", output_field[i],
                     pointer(g.outputs[i], false), t.bytes());
  }
  s += "}\n\n";
  s += fmt::format("}}  // namespace {}\n", o.name_space);
  result.header = h;
  mark_unread_pool_parts(pool, &s);
  result.source = s;
  return result;
}

}  // namespace i2x::codegen
