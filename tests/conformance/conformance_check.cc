#include "conformance_check.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

namespace i2x::conformance {
namespace {

// Joins its arguments as text (no fmt here: this also builds for aarch64,
// where only the test libraries are installed).
template <class... Args>
std::string cat(const Args&... args) {
  std::ostringstream out;
  (out << ... << args);
  return out.str();
}

size_t dtype_size(int dtype) {
  switch (dtype) {
    case 1:
    case 6:
    case 12:
      return 4;  // float, int32, uint32
    case 2:
    case 3:
    case 9:
      return 1;  // uint8, int8, bool
    case 4:
    case 5:
      return 2;  // uint16, int16
    case 7:
    case 11:
    case 13:
      return 8;  // int64, double, uint64
    default:
      return 0;
  }
}

bool read_file(const std::string& path, std::vector<unsigned char>* bytes) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  bytes->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return true;
}

template <class T>
double worst(const unsigned char* actual, const unsigned char* expected, size_t n, double tol,
             size_t* bad_index) {
  double max_error = 0.0;
  for (size_t i = 0; i < n; ++i) {
    T a;
    T e;
    std::memcpy(&a, actual + i * sizeof(T), sizeof(T));
    std::memcpy(&e, expected + i * sizeof(T), sizeof(T));
    const double da = static_cast<double>(a);
    const double de = static_cast<double>(e);
    if (std::isnan(da) && std::isnan(de)) continue;
    if (std::isinf(de) && da == de) continue;
    const double err = std::fabs(da - de);
    const double allowed = tol + tol * std::fabs(de);
    if (!(err <= allowed) && *bad_index == SIZE_MAX) *bad_index = i;
    if (err > max_error || std::isnan(err)) max_error = std::isnan(err) ? INFINITY : err;
  }
  return max_error;
}

}  // namespace

double tolerance_for(const std::string& case_name) {
  // float Pow and Exp go through double in numpy's reference, float here.
  if (case_name.find("pow") != std::string::npos) return 1e-4;
  return 1e-5;
}

CaseResult check_case(const i2x::generated::BatchModel& model, const std::string& case_dir) {
  CaseResult r;
  if (model.run == nullptr) {
    r.message = cat("generation failed: ", model.error);
    return r;
  }
  r.generated = true;
  std::vector<std::vector<unsigned char>> inputs(model.input_count);
  std::vector<const void*> in_ptrs;
  for (size_t i = 0; i < model.input_count; ++i) {
    const auto& info = model.inputs[i];
    if (!read_file(cat(case_dir, "/input_", i, ".bin"), &inputs[i]) ||
        inputs[i].size() != info.elements * dtype_size(info.dtype)) {
      r.message = cat("input ", i, " ('", info.name, "'): missing or wrong size");
      return r;
    }
    inputs[i].resize(inputs[i].size() + 1);  // never a null pointer for an empty tensor
    in_ptrs.push_back(inputs[i].data());
  }
  std::vector<std::vector<unsigned char>> outputs(model.output_count);
  std::vector<void*> out_ptrs;
  for (size_t i = 0; i < model.output_count; ++i) {
    outputs[i].assign(model.outputs[i].elements * dtype_size(model.outputs[i].dtype) + 1, 0xAB);
    out_ptrs.push_back(outputs[i].data());
  }
  model.run(in_ptrs.data(), out_ptrs.data());
  const double tol = tolerance_for(model.name);
  r.passed = true;
  for (size_t i = 0; i < model.output_count; ++i) {
    const auto& info = model.outputs[i];
    std::vector<unsigned char> expected;
    const size_t bytes = info.elements * dtype_size(info.dtype);
    if (!read_file(cat(case_dir, "/output_", i, ".bin"), &expected) || expected.size() != bytes) {
      r.passed = false;
      r.message += cat("output ", i, " ('", info.name, "'): expected ", bytes,
                       " bytes, reference has ", expected.size(), "; ");
      continue;
    }
    size_t bad = SIZE_MAX;
    double err = 0.0;
    switch (info.dtype) {
      case 1:
        err = worst<float>(outputs[i].data(), expected.data(), info.elements, tol, &bad);
        break;
      case 11:
        err = worst<double>(outputs[i].data(), expected.data(), info.elements, tol, &bad);
        break;
      default:
        for (size_t b = 0; b < bytes; ++b) {
          if (outputs[i][b] != expected[b]) {
            bad = b / dtype_size(info.dtype);
            break;
          }
        }
    }
    r.max_error = std::max(r.max_error, err);
    if (bad != SIZE_MAX) {
      r.passed = false;
      r.message += cat("output ", i, " ('", info.name, "') differs first at element ", bad,
                       " (max error ", err, "); ");
    }
  }
  return r;
}

}  // namespace i2x::conformance
