// ONNX's own backend node tests, generated, compiled and run: one ctest entry
// per case.
#include <gtest/gtest.h>

#include <string>

#include "conformance_check.h"

namespace {

std::vector<const i2x::generated::BatchModel*> all_models() {
  std::size_t count = 0;
  const auto* models = i2x::generated::batch_models(&count);
  std::vector<const i2x::generated::BatchModel*> out;
  for (std::size_t i = 0; i < count; ++i) out.push_back(&models[i]);
  return out;
}

class Conformance : public ::testing::TestWithParam<const i2x::generated::BatchModel*> {};

TEST_P(Conformance, MatchesReference) {
  const auto& model = *GetParam();
  const auto r =
      i2x::conformance::check_case(model, std::string(I2X_CONFORMANCE_CASES) + "/" + model.name);
  EXPECT_TRUE(r.passed) << r.message;
}

INSTANTIATE_TEST_SUITE_P(Onnx, Conformance, ::testing::ValuesIn(all_models()),
                         [](const auto& info) { return std::string(info.param->name); });

}  // namespace
