// The generator on its own test graphs: what it reports and what it rejects.
#include "i2x/codegen/generate.h"

#include <gtest/gtest.h>

#include <string>

namespace i2x::codegen {
namespace {

const std::string kModels = I2X_TEST_MODELS;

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

TEST(Generate, MissingFileFails) {
  EXPECT_THROW(generate(kModels + "/nope.onnx", "", PassOptions{}, EmitOptions{}), GenerationError);
}

}  // namespace
}  // namespace i2x::codegen
