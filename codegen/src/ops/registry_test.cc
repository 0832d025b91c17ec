// The op records: unique, complete, and what emission takes from them.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "i2x/codegen/generate.h"
#include "i2x/codegen/ops.h"

namespace i2x::codegen {
namespace {

TEST(OpRecords, NamesAreUniqueAndSorted) {
  const auto& records = op_records();
  ASSERT_FALSE(records.empty());
  for (size_t i = 1; i < records.size(); ++i) {
    EXPECT_LT(records[i - 1].name, records[i].name);
  }
  for (const OpRecord& r : records) EXPECT_EQ(find_op(r.name), &r) << r.name;
  EXPECT_EQ(find_op("Erf"), nullptr);
}

TEST(OpRecords, EveryOpReadFromOnnxLowersOnTheFloatPath) {
  for (const OpRecord& r : op_records()) {
    // A pass's own call, or the fixed-point path's boundary (quantize.cc).
    if (r.listing == OpListing::kInternal && r.lowering_for(NumericPath::kFloat) == nullptr)
      continue;
    EXPECT_NE(r.lowering_for(NumericPath::kFloat), nullptr) << r.name;
  }
}

TEST(OpRecords, KernelHeadersExist) {
  const std::filesystem::path include =
      std::filesystem::path(I2X_SOURCE_DIR) / "runtime/kernels/include/i2x/kernels";
  for (const OpRecord& r : op_records()) {
    for (const std::string& h : r.headers) {
      EXPECT_TRUE(std::filesystem::exists(include / (h + ".h"))) << r.name << ": " << h;
    }
  }
}

TEST(OpRecords, ListedOpsAreTheRecordsReadFromOnnx) {
  std::set<std::string> expected;
  for (const OpRecord& r : op_records()) {
    if (r.listing != OpListing::kInternal) expected.insert(r.name);
  }
  const auto& listed = supported_ops();
  EXPECT_EQ(std::set<std::string>(listed.begin(), listed.end()), expected);
  EXPECT_EQ(expected.count("I2xMatMul"), 0u);
  EXPECT_EQ(expected.count("Shape"), 1u);
}

TEST(OpRecords, RuntimeInputsSayWhichOperandsAreRead) {
  EXPECT_TRUE(find_op("Reshape")->runtime_inputs.indices.empty());
  EXPECT_FALSE(find_op("Reshape")->runtime_inputs.all);
  EXPECT_TRUE(find_op("Slice")->runtime_inputs.reads(0));
  EXPECT_FALSE(find_op("Slice")->runtime_inputs.reads(1));
  EXPECT_TRUE(find_op("Concat")->runtime_inputs.reads(7));
}

Graph one_relu(DType dtype, bool quantized) {
  Graph g;
  Tensor x;
  x.name = "x";
  x.dtype = dtype;
  x.shape = {4};
  x.shape_known = true;
  x.kind = TensorKind::kInput;
  if (quantized) x.quant.scale = {0.5f};
  Tensor y;
  y.name = "y";
  const int in = g.add_tensor(x);
  const int out = g.add_tensor(y);
  Node n;
  n.name = "relu";
  n.op = "Relu";
  n.inputs = {in};
  n.outputs = {out};
  g.nodes.push_back(n);
  return g;
}

TEST(OpRecords, AQuantizedNodeNeedsALoweringForItsPath) {
  Graph g = one_relu(DType::kFloat, false);
  EXPECT_EQ(numeric_path(g, g.nodes[0]), NumericPath::kFloat);
  lower_node(g, g.nodes[0]);
  EXPECT_TRUE(static_cast<bool>(g.nodes[0].call.emit));

  Graph q = one_relu(DType::kInt8, true);
  EXPECT_EQ(numeric_path(q, q.nodes[0]), NumericPath::kInt8);
  // Relu has an int8 lowering (q_leaky_relu) once its output has a storage type.
  for (Tensor& t : q.tensors) {
    t.quant.storage = DType::kInt8;
    t.quant.scale = {0.5f};
  }
  lower_node(q, q.nodes[0]);
  EXPECT_NE(
      q.nodes[0].call.emit({"x", ""}, {"y"}).find("q_leaky_relu_vec<std::int8_t, std::int8_t>"),
      std::string::npos);
  // Exp has none: generation fails naming the path.
  q.nodes[0].op = "Exp";
  try {
    lower_node(q, q.nodes[0]);
    FAIL() << "Exp has no int8 lowering";
  } catch (const GenerationError& e) {
    EXPECT_NE(std::string(e.what()).find("no int8 lowering"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace i2x::codegen
