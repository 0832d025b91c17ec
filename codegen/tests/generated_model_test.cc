// The attention test graph, generated at build time, used as an integrator
// would: init() once with the map, run() per cycle.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "attention_model.h"
#include "i2x/kernels/matmul.h"
#include "i2x/testing/allocation_counter.h"

namespace {

using i2x::test_models::Attention;

template <class T>
std::vector<T> load(const std::string& name, std::size_t count) {
  std::ifstream in(std::string(I2X_TEST_MODELS) + "/attention_" + name + ".bin", std::ios::binary);
  std::vector<T> v(count);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(count * sizeof(T)));
  EXPECT_TRUE(in.good()) << name;
  return v;
}

struct Scene {
  std::vector<float> lanes = load<float>("lanes", Attention::k_lanes_elements);
  std::vector<float> agents = load<float>("agents", Attention::k_agents_elements);
  std::vector<int64_t> neighbours = load<int64_t>("neighbours", Attention::k_neighbours_elements);
  std::vector<float> head_expected = load<float>("head", Attention::k_head_elements);
  std::vector<float> pooled_expected = load<float>("pooled", Attention::k_pooled_elements);
  std::vector<float> head = std::vector<float>(Attention::k_head_elements);
  std::vector<float> pooled = std::vector<float>(Attention::k_pooled_elements);

  Attention::Inputs inputs() const {
    return {.agents = agents.data(), .neighbours = neighbours.data()};
  }
  Attention::Outputs outputs() { return {.head = head.data(), .pooled = pooled.data()}; }
  Attention::StaticInputs map() const { return {.lanes = lanes.data()}; }
  // The caller's scratch workspace.
  std::unique_ptr<Attention::Workspace> workspace = std::make_unique<Attention::Workspace>();
  unsigned char* scratch() { return workspace->bytes; }
};

float max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  float worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::fabs(a[i] - b[i]));
  return worst;
}

TEST(GeneratedModel, CardSizesAreCompileTimeConstants) {
  static_assert(Attention::kN_max == 32);
  static_assert(Attention::k_agents_elements == 32 * 8);
  static_assert(Attention::kArenaBytes >= Attention::kPeakLiveBytes);
  SUCCEED();
}

TEST(GeneratedModel, MatchesNumpyReference) {
  Scene s;
  auto model = std::make_unique<Attention>();
  model->init(s.map(), s.scratch());
  model->run(s.inputs(), s.outputs(), s.scratch());
  EXPECT_LT(max_abs_diff(s.head, s.head_expected), 1e-4f);
  EXPECT_LT(max_abs_diff(s.pooled, s.pooled_expected), 1e-4f);
  EXPECT_EQ(model->index_errors(), 0);
}

TEST(GeneratedModel, RunMakesNoHeapAllocation) {
  Scene s;
  auto model = std::make_unique<Attention>();
  model->init(s.map(), s.scratch());
  const auto in = s.inputs();
  const auto out = s.outputs();
  i2x::testing::CountAllocations counter;
  for (int cycle = 0; cycle < 10; ++cycle) model->run(in, out, s.scratch());
  EXPECT_EQ(counter.count(), 0u);
}

TEST(GeneratedModel, TheCounterSeesAnAllocation) {
  i2x::testing::CountAllocations counter;
  auto* p = new std::vector<int>(100);
  const uint64_t counted = counter.count();
  delete p;
  EXPECT_GE(counted, 1u);
}

TEST(GeneratedModel, EigenGemmAtModelSizesMakesNoHeapAllocation) {
  // N_max * K = 1536 rows through a hidden-64 layer, and a wider one: large
  // enough for Eigen's blocked (cache-tiled) product.
  for (const auto [m, k, n] :
       {std::array<int64_t, 3>{1536, 64, 64}, std::array<int64_t, 3>{1536, 256, 256},
        std::array<int64_t, 3>{1024, 1024, 1024}}) {
    std::vector<float> a(static_cast<std::size_t>(m * k), 0.5f);
    std::vector<float> b(static_cast<std::size_t>(k * n), 0.25f);
    std::vector<float> y(static_cast<std::size_t>(m * n));
    i2x::kernels::MatMulShape shape;
    shape.m = m;
    shape.k = k;
    shape.n = n;
    i2x::testing::CountAllocations counter;
    i2x::kernels::matmul(shape, a.data(), b.data(), y.data());
    EXPECT_EQ(counter.count(), 0u) << m << "x" << k << "x" << n;
    EXPECT_FLOAT_EQ(y[0], 0.125f * static_cast<float>(k));
  }
}

TEST(GeneratedModel, StaticPartRunsOnceInInit) {
  Scene s;
  auto model = std::make_unique<Attention>();
  model->init(s.map(), s.scratch());
  // The caller's map buffer may change or go away after init(): run() must
  // not read it.
  std::fill(s.lanes.begin(), s.lanes.end(), 1e6f);
  model->run(s.inputs(), s.outputs(), s.scratch());
  EXPECT_LT(max_abs_diff(s.head, s.head_expected), 1e-4f);
  // A new map takes effect through init() again.
  model->init(s.map(), s.scratch());
  model->run(s.inputs(), s.outputs(), s.scratch());
  EXPECT_GT(max_abs_diff(s.head, s.head_expected), 1e-2f);
}

TEST(GeneratedModel, OutOfRangeNeighbourIsCountedAndTheRestIsKept) {
  Scene s;
  auto model = std::make_unique<Attention>();
  model->init(s.map(), s.scratch());
  s.neighbours[0] = 1000;  // agent 0's first neighbour is garbage
  model->run(s.inputs(), s.outputs(), s.scratch());
  EXPECT_EQ(model->index_errors(), 1);
  // head does not depend on the indices; agents 1.. pool only good rows.
  EXPECT_LT(max_abs_diff(s.head, s.head_expected), 1e-4f);
  for (std::size_t i = 4; i < s.pooled.size(); ++i)
    EXPECT_NEAR(s.pooled[i], s.pooled_expected[i], 1e-4f) << i;
  for (std::size_t i = 0; i < 4; ++i) EXPECT_TRUE(std::isfinite(s.pooled[i]));
}

}  // namespace
