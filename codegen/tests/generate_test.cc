// The generator on its own test graphs: what it reports and what it rejects.
#include "i2x/codegen/generate.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

namespace i2x::codegen {
namespace {

const std::string kModels = I2X_TEST_MODELS;
const std::string kRealOnnx = std::string(I2X_SOURCE_DIR) + "/models/i2xtraj-rt/i2xtraj_rt.onnx";
const std::string kRealCard = std::string(I2X_SOURCE_DIR) + "/models/i2xtraj-rt/model_card.json";

// The committed model's card with one edit, written beside the test binary.
std::string edited_card(const std::string& name, const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json card = nlohmann::json::parse(std::ifstream(kRealCard));
  edit(card);
  const std::string path =
      (std::filesystem::temp_directory_path() / ("i2x_codegen_" + name + ".json")).string();
  std::ofstream(path) << card.dump();
  return path;
}

std::string error_of(const std::string& onnx, const std::string& card, ImportOptions import = {}) {
  try {
    generate(onnx, card, PassOptions{}, EmitOptions{}, import);
  } catch (const GenerationError& e) {
    return e.what();
  }
  return "";
}

Generated attention() {
  return generate(kModels + "/attention.onnx", kModels + "/attention.json", PassOptions{},
                  EmitOptions{});
}

int count_op(const Graph& g, const std::string& op) {
  int n = 0;
  for (const Node& node : g.nodes) n += node.op == op ? 1 : 0;
  return n;
}

TEST(Generate, FoldsTheShapeChainAndDropsTheDeadBranch) {
  const Generated m = attention();
  EXPECT_EQ(count_op(m.graph, "Shape"), 0);
  EXPECT_EQ(count_op(m.graph, "Concat"), 0);  // folded to a constant shape
  EXPECT_EQ(count_op(m.graph, "Exp"), 0);     // dead
  EXPECT_GE(m.stats.folded, 2);
  EXPECT_EQ(m.stats.removed, 1);
}

TEST(Generate, FusesMatMulBiasRelu) {
  const Generated m = attention();
  // lane and agent encoders: MatMul + Add + Relu; the head: MatMul + Add.
  EXPECT_EQ(count_op(m.graph, "I2xMatMul"), 3);
  EXPECT_EQ(count_op(m.graph, "Relu"), 0);
  EXPECT_EQ(m.stats.fused, 5);
  const Generated unfused = generate(kModels + "/attention.onnx", kModels + "/attention.json",
                                     PassOptions{false}, EmitOptions{});
  EXPECT_EQ(count_op(unfused.graph, "I2xMatMul"), 0);
  EXPECT_EQ(count_op(unfused.graph, "Relu"), 2);
}

TEST(Generate, HoistsTheMapEncoderIntoInit) {
  const Generated m = attention();
  for (const Node& n : m.graph.nodes) {
    const bool map_only = n.name == "lane_mm" || n.name == "lane_t";
    EXPECT_EQ(n.in_init, map_only) << n.name;
  }
  // init() holds the hoisted calls; run() does not repeat them.
  const std::string& src = m.code.source;
  const size_t init = src.find("::init(");
  const size_t run = src.find("::run(");
  ASSERT_NE(init, std::string::npos);
  ASSERT_NE(run, std::string::npos);
  EXPECT_NE(src.find("// lane_mm", init), std::string::npos);
  EXPECT_EQ(src.find("// lane_mm", run), std::string::npos);
}

TEST(Generate, ArenaIsAtLeastThePeakAndFarBelowTheSum) {
  const Generated m = attention();
  int64_t sum = 0;
  for (const Buffer& b : m.plan.buffers) sum += b.size;
  EXPECT_GE(m.plan.arena_bytes, m.plan.peak_live_bytes);
  EXPECT_LT(m.plan.arena_bytes, sum);
  EXPECT_GT(m.plan.in_place, 0);
}

TEST(Generate, UnsupportedOperatorFailsWithTheNodeName) {
  try {
    generate(kModels + "/unsupported.onnx", "", PassOptions{}, EmitOptions{});
    FAIL() << "generation should fail";
  } catch (const GenerationError& e) {
    EXPECT_NE(std::string(e.what()).find("the_erf"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not supported"), std::string::npos) << e.what();
  }
}

TEST(Generate, UnknownAttributeFailsWithItsName) {
  try {
    generate(kModels + "/unknown_attribute.onnx", "", PassOptions{}, EmitOptions{});
    FAIL() << "generation should fail";
  } catch (const GenerationError& e) {
    EXPECT_NE(std::string(e.what()).find("odd_softmax"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("temperature"), std::string::npos) << e.what();
  }
}

TEST(Generate, DynamicShapeWithoutACardFails) {
  try {
    generate(kModels + "/dynamic.onnx", "", PassOptions{}, EmitOptions{});
    FAIL() << "generation should fail";
  } catch (const GenerationError& e) {
    EXPECT_NE(std::string(e.what()).find("batch"), std::string::npos) << e.what();
  }
}

TEST(Generate, ResizeErrorNamesTheDimensionNotTheElementSize) {
  ImportOptions import;
  import.dims["N_max"] = 4;
  const std::string error =
      error_of(kModels + "/sized_constant.onnx", kModels + "/sized_constant.json", import);
  EXPECT_NE(error.find("constant 'offsets' of shape [8, 4] is sized by N_max (= 8)"),
            std::string::npos)
      << error;
  EXPECT_EQ(error.find("sized by 4"), std::string::npos) << error;
}

TEST(Generate, IncludesTheKernelHeadersOfItsOpsOnly) {
  const std::string& src = attention().code.source;
  for (const char* h : {"matmul", "softmax", "layer_norm", "gather", "reduce", "binary", "copy"}) {
    EXPECT_NE(src.find(std::string("#include \"i2x/kernels/") + h + ".h\""), std::string::npos)
        << h;
  }
  for (const char* h : {"topk", "gatv2"}) {
    EXPECT_EQ(src.find(std::string("#include \"i2x/kernels/") + h + ".h\""), std::string::npos)
        << h;
  }
}

TEST(Generate, MissingFileFails) {
  EXPECT_THROW(generate(kModels + "/nope.onnx", "", PassOptions{}, EmitOptions{}), GenerationError);
}

}  // namespace
}  // namespace i2x::codegen

namespace i2x::codegen {
namespace {

TEST(Generate, FusesEveryGatv2AttentionOfTheRealModelAndSaysWhyNotElsewhere) {
  EmitOptions emit;
  emit.blob_path = "/dev/null";
  const Generated m = generate(kRealOnnx, kRealCard, PassOptions{}, emit);
  int fused = 0;
  int kept = 0;
  for (const std::string& line : m.stats.attention) {
    fused += line.find(": fused") != std::string::npos ? 1 : 0;
    kept += line.find("not fused") != std::string::npos ? 1 : 0;
  }
  EXPECT_EQ(fused, 11);  // 2 + 3 per iteration of GATv2 layers, the map's, the proposals'
  EXPECT_EQ(count_op(m.graph, "I2xGatv2"), 11);
  EXPECT_EQ(count_op(m.graph, "LeakyRelu"), 0);
  // The output softmax over the modes is no attention: it stays, with its reason.
  EXPECT_EQ(kept, 1);
  EXPECT_EQ(count_op(m.graph, "Softmax"), 1);
  // Below the arena of the unfused graph, which materialises [N, K, k, D].
  PassOptions unfused_attention;
  unfused_attention.fuse_attention = false;
  const Generated u = generate(kRealOnnx, kRealCard, unfused_attention, emit);
  EXPECT_EQ(count_op(u.graph, "I2xGatv2"), 0);
  EXPECT_LT(m.plan.arena_bytes * 2, u.plan.arena_bytes);
}

TEST(Generate, ComputesEachFactoredSumOnceForAllItsProjections) {
  EmitOptions emit;
  emit.blob_path = "/dev/null";
  const Generated m = generate(kRealOnnx, kRealCard, PassOptions{}, emit);
  // Keys and values of an attention project the same (A + B): one sum feeds both.
  EXPECT_GE(m.stats.merged, 5);
  std::set<std::pair<std::string, std::vector<int>>> seen;
  for (const Node& n : m.graph.nodes) {
    if (n.call.counts_index_errors || !n.attributes.empty()) continue;
    EXPECT_TRUE(seen.insert({n.op, n.inputs}).second) << n.name << " repeats an earlier node";
  }
  PassOptions unfused;
  unfused.fuse = false;
  EXPECT_EQ(generate(kRealOnnx, kRealCard, unfused, emit).stats.merged, 0);
}

// Issue 16's graph: the per-agent mode sort's one-hot permutation product is a
// GatherElements, and the smooth decoder's basis (a constant left operand)
// moves to the right, where the fixed-point path has int8 weights.
TEST(Generate, PermutesModesByAGatherAndPutsTheBasisOnTheRight) {
  EmitOptions emit;
  emit.blob_path = "/dev/null";
  const Generated m = generate(kRealOnnx, kRealCard, PassOptions{}, emit);
  nlohmann::json card = nlohmann::json::parse(std::ifstream(kRealCard));
  const bool sorted = card["switches"].value("sort_modes", false);
  EXPECT_EQ(count_op(m.graph, "GatherElements"), sorted ? 1 : 0);
  EXPECT_EQ(count_op(m.graph, "Equal"), 0);
  for (const Node& n : m.graph.nodes) {
    if (n.op == "MatMul" || n.op == "I2xMatMul") {
      EXPECT_FALSE(m.graph.at(n.inputs[0]).is_constant()) << n.name;
    }
  }
}

TEST(Generate, CardMustMatchTheOnnxFile) {
  const std::string hash =
      edited_card("hash", [](nlohmann::json& c) { c["onnx_sha256"] = std::string(64, '0'); });
  EXPECT_NE(error_of(kRealOnnx, hash).find("onnx_sha256"), std::string::npos);
  const std::string name =
      edited_card("name", [](nlohmann::json& c) { c["inputs"][0]["name"] = "lane_attributes"; });
  EXPECT_NE(error_of(kRealOnnx, name).find("'lane_attributes' is not a graph inputs"),
            std::string::npos);
  const std::string shape =
      edited_card("shape", [](nlohmann::json& c) { c["outputs"][0]["shape"][1] = 5; });
  EXPECT_NE(error_of(kRealOnnx, shape).find("traj_map' has shape"), std::string::npos);
  const std::string dtype =
      edited_card("dtype", [](nlohmann::json& c) { c["inputs"][1]["dtype"] = "float32"; });
  EXPECT_NE(error_of(kRealOnnx, dtype).find("int64 in the graph"), std::string::npos);
  const std::string missing = edited_card(
      "missing", [](nlohmann::json& c) { c["outputs"].erase(c["outputs"].size() - 1); });
  EXPECT_NE(error_of(kRealOnnx, missing).find("'mode_order' is missing from the card"),
            std::string::npos);
}

const std::string kRealParams =
    std::string(I2X_SOURCE_DIR) + "/models/i2xtraj-rt/quant_params.json";

// The committed parameter file with one edit, written beside the test binary.
std::string edited_params(const std::string& name,
                          const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json q = nlohmann::json::parse(std::ifstream(kRealParams));
  edit(q);
  const std::string path =
      (std::filesystem::temp_directory_path() / ("i2x_codegen_quant_" + name + ".json")).string();
  std::ofstream(path) << q.dump();
  return path;
}

// The fixed-point path refuses a parameter file of another ONNX file (its
// onnx_sha256) or of another format, naming both.
TEST(Generate, QuantParamsMustMatchTheOnnxFile) {
  ImportOptions import;
  import.quant_params =
      edited_params("hash", [](nlohmann::json& q) { q["onnx_sha256"] = std::string(64, 'a');
});
const std::string e = error_of(kRealOnnx, kRealCard, import);
EXPECT_NE(e.find("do not match"), std::string::npos) << e;
EXPECT_NE(e.find(std::string(64, 'a')), std::string::npos) << e;
  import.quant_params =
      edited_params("format", [](nlohmann::json& q) { q["format"] = "i2x-quant-params/0";
  }  // namespace
);
EXPECT_NE(error_of(kRealOnnx, kRealCard, import).find("i2x-quant-params/1"), std::string::npos);
// The committed file itself matches the committed model (generation goes on
// past the check, to the emitter's want of a blob path here).
import.quant_params = kRealParams;
EXPECT_EQ(error_of(kRealOnnx, kRealCard, import).find("do not match"), std::string::npos);
}  // namespace i2x::codegen

std::string base64(const std::vector<int8_t>& bytes) {
  static const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (size_t i = 0; i < bytes.size(); i += 3) {
    uint32_t bits = 0;
    for (size_t k = 0; k < 3; ++k)
      bits = bits << 8 | (i + k < bytes.size() ? static_cast<uint8_t>(bytes[i + k]) : 0u);
    const size_t n = std::min<size_t>(3, bytes.size() - i);
    for (size_t k = 0; k < 4; ++k) out += k <= n ? digits[(bits >> (18 - 6 * k)) & 63] : '=';
  }
  return out;
}

Generated fixed_model(const std::string& params) {
  ImportOptions import;
  import.quant_params = params;
  EmitOptions emit;
  emit.blob_path = "/dev/null";
  return generate(kRealOnnx, kRealCard, PassOptions{}, emit, import);
}

// A weight's calibrated codes (quant.gptq) are the generated int8 weight's
// bits, in the [K, N] layout the kernels take whichever way the ONNX stores
// it; codes that are not base64, do not fit the weight, or were computed at
// another scale are refused with the tensor's name.
TEST(Generate, FixedPointTakesTheCalibratedWeightCodes) {
  const Generated plain = fixed_model(kRealParams);
  const nlohmann::json file = nlohmann::json::parse(std::ifstream(kRealParams));
  std::map<bool, std::string> by_layout;  // a weight stored [K, N], one [N, K] (Gemm transB)
  for (const auto& [name, e] : file.at("tensors").items()) {
    const int id = plain.graph.find(name);
    const int q = plain.graph.find(name + "/int8");
    if (e.at("kind") != "weight" || id < 0 || q < 0) continue;
    const auto& shape = plain.graph.at(id).shape;
    if (shape.size() == 2 && shape[0] != shape[1])
      by_layout.emplace(plain.graph.at(q).shape[0] != shape[0], name);
  }
  ASSERT_EQ(by_layout.size(), 2u);
  std::vector<std::string> picked;
  for (const auto& [transposed, name] : by_layout) picked.push_back(name);
  std::map<std::string, std::vector<int8_t>> codes;
  for (const std::string& name : picked) {
    const auto& shape = plain.graph.at(plain.graph.find(name)).shape;
    std::vector<int8_t>& c = codes[name];
    for (int64_t i = 0; i < shape[0] * shape[1]; ++i)
      c.push_back(static_cast<int8_t>(i % 255 - 127));
  }
  const Generated coded = fixed_model(edited_params("codes", [&](nlohmann::json& q) {
    for (const auto& [name, c] : codes) q["tensors"][name]["codes"] = base64(c);
  }));
  for (const auto& [name, c] : codes) {
    const auto& shape = coded.graph.at(coded.graph.find(name)).shape;
    const Tensor& w = coded.graph.at(coded.graph.find(name + "/int8"));
    const bool transposed = w.shape[0] != shape[0];
    const int64_t rows = w.shape[0], cols = w.shape[1];
    for (int64_t k = 0; k < rows; ++k) {
      for (int64_t j = 0; j < cols; ++j) {
        const size_t src = static_cast<size_t>(transposed ? j * rows + k : k * cols + j);
        ASSERT_EQ(static_cast<int8_t>(w.data[static_cast<size_t>(k * cols + j)]), c[src])
            << name << " " << k << " " << j;
      }
    }
  }
  const std::string one = picked[0];
  auto refused = [&](const std::string& why, const std::function<void(nlohmann::json&)>& edit) {
    ImportOptions import;
    import.quant_params = edited_params("bad_codes", edit);
    const std::string e = error_of(kRealOnnx, kRealCard, import);
    EXPECT_NE(e.find(why), std::string::npos) << e;
    EXPECT_NE(e.find(one), std::string::npos) << e;
  };
  refused("not base64", [&](nlohmann::json& q) { q["tensors"][one]["codes"] = "@@@@"; });
  refused("not base64", [&](nlohmann::json& q) { q["tensors"][one]["codes"] = "AAA"; });
  refused("-128", [&](nlohmann::json& q) { q["tensors"][one]["codes"] = base64({1, -128, 2}); });
  refused("do not fit", [&](nlohmann::json& q) { q["tensors"][one]["codes"] = base64({1, 2, 3}); });
  refused("output channels", [&](nlohmann::json& q) {  // scales along the other axis
    q["tensors"][one]["codes"] = base64(codes[one]);
    const auto& shape = plain.graph.at(plain.graph.find(one)).shape;
    const auto& int8 = plain.graph.at(plain.graph.find(one + "/int8")).shape;
    const int64_t other = int8[1] == shape[0] ? shape[1] : shape[0];
    q["tensors"][one]["scales"] = std::vector<double>(static_cast<size_t>(other), 0.01);
  });
  {
    ImportOptions import;  // codes for a weight the graph does not have
    import.quant_params = edited_params("stray_codes", [&](nlohmann::json& q) {
      q["tensors"]["no_such_weight"] = {
          {"kind", "weight"}, {"dtype", "int8"}, {"scales", {0.01}}, {"codes", base64({1})}};
  });
  const std::string e = error_of(kRealOnnx, kRealCard, import);
  EXPECT_NE(e.find("'no_such_weight' has calibrated codes, but the graph has no tensor"),
            std::string::npos)
      << e;
}
refused("calibrate again", [&](nlohmann::json& q) {
  q["tensors"][one]["codes"] = base64(codes[one]);
  q["tensors"][one]["scales"][0] = q["tensors"][one]["scales"][0].get<double>() * 2.0;
});
}

// The fixed-point path takes every LayerNorm -> Relu pair of the committed
// model into one call (the kernel test proves the fused call's bits, the
// fixed golden test the model's), and leaves no Relu node behind.
TEST(Generate, FixedPointFusesEveryLayerNormRelu) {
  ImportOptions import;
  import.quant_params = std::string(I2X_SOURCE_DIR) + "/models/i2xtraj-rt/quant_params.json";
  EmitOptions emit;
  emit.blob_path = "/dev/null";
  const Generated m = generate(kRealOnnx, kRealCard, PassOptions{}, emit, import);
  EXPECT_EQ(m.quant.fused_activations, 10);
  for (const Node& n : m.graph.nodes) EXPECT_NE(n.op, "Relu") << n.name;
  EXPECT_NE(m.code.source.find("q_layer_norm_leaky_relu_vec<"), std::string::npos);
}

// The two spatial attentions (the neighbour's key row per mode, gathered per (query, key)) get
// their key rows rescaled once (I2xGatv2WideKeys, read through QGatv2Rows::wide); no other
// attention does (their key rows do not depend on the query: the kernel caches their terms).
TEST(Generate, FixedPointWidensTheSpatialKeysOnce) {
  const Generated m = fixed_model(kRealParams);
  std::vector<std::string> widened;
  for (const Node& n : m.graph.nodes) {
    if (n.op == "I2xGatv2WideKeys") widened.push_back(n.name);
  }
  EXPECT_EQ(widened, (std::vector<std::string>{"/net/spatial.0/ReduceSum/gatv2/wide_keys",
                                               "/net/spatial.1/ReduceSum/gatv2/wide_keys"}));
  EXPECT_NE(m.code.source.find("q_gatv2_widen_keys_vec("), std::string::npos);
}

TEST(Generate, ResizesTheAgentDimension) {
  ImportOptions import;
  import.dims["N_max"] = 64;
  EmitOptions emit;
  emit.blob_path = "/dev/null";
  const Generated m = generate(kRealOnnx, kRealCard, PassOptions{}, emit, import);
  EXPECT_EQ(m.graph.sizes.at("N_max"), 64);
  const Tensor& traj = m.graph.at(m.graph.outputs[0]);
  EXPECT_EQ(traj.shape, (std::vector<int64_t>{64, 6, 50, 2}));
  EXPECT_EQ(m.graph.at(m.graph.outputs[3]).shape, (std::vector<int64_t>{6}));
  // The same weights blob as at the card's size.
  ImportOptions same;
  same.dims["N_max"] = 256;
  const Generated full = generate(kRealOnnx, kRealCard, PassOptions{}, emit, same);
  EXPECT_EQ(m.code.blob_hash, full.code.blob_hash);
  EXPECT_FALSE(m.code.blob_hash.empty());
}

TEST(Generate, ResizeFailsWhereTheSizeCannotBeToldApart) {
  ImportOptions import;
  import.dims["k_agents"] = 8;  // 16, as are k_lanes and L_max
  EXPECT_NE(error_of(kRealOnnx, kRealCard, import).find("cannot be told apart"), std::string::npos);
  ImportOptions unknown;
  unknown.dims["agents"] = 8;
  EXPECT_NE(error_of(kRealOnnx, kRealCard, unknown).find("has no size 'agents'"),
            std::string::npos);
  // lanes_count (512) sizes static inputs and lane tensors inside the graph.
  ImportOptions lanes;
  lanes.dims["lanes_count"] = 256;
  EXPECT_NE(error_of(kRealOnnx, kRealCard, lanes), "");
}

}  // namespace
}  // namespace i2x::codegen
