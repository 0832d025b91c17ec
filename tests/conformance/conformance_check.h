// Runs one generated conformance model on its inputs and compares with the
// outputs ONNX's reference wrote.
#pragma once

#include <string>

#include "batch_registry.h"

namespace i2x::conformance {

struct CaseResult {
  bool generated = false;
  bool passed = false;
  double max_error = 0.0;  // largest |actual - expected| over float outputs
  std::string message;
};

// Absolute + relative tolerance for float outputs (1e-5 each, as onnx2c uses);
// looser for ops whose math differs from numpy's in the last bits.
double tolerance_for(const std::string& case_name);

CaseResult check_case(const i2x::generated::BatchModel& model, const std::string& case_dir);

}  // namespace i2x::conformance
