// The layer-by-layer float-vs-fixed error report (issue 19): the float and
// fixed-point models generated with --taps run the golden scenes; every
// tensor the fixed graph computes is dequantized (real = scale x code) and
// compared with the float graph's tensor of the same name. Per tensor: its
// storage, scale, range (max |float|), the max and mean absolute error in
// real units and relative to the range, and the mean error in steps of its
// own scale (LSB). The first tensor whose error leaves quantization noise
// (max error beyond kDivergedFraction or mean error beyond kMeanFraction of
// its range) is named: the lowering to look at.
//
//   i2xtraj_rt_fixed_layer_report --out tests/golden/i2xtraj_rt_fixed_layers.md [--check]
// (the committed report; regenerate it when the model or its parameters change)
// --check: exit 1 when the outputs or any tensor exceed the bounds below.
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "i2x/testing/golden_scene.h"
#include "i2xtraj_rt_fixed_taps.h"
#include "i2xtraj_rt_taps.h"

namespace {

using FloatTaps = i2x::models::I2xTrajRtTaps;
using FixedTaps = i2x::models::I2xTrajRtFixedTaps;

// onnx::TensorProto::DataType codes of the tapped tensors.
double element(int dtype, const void* data, size_t i) {
  switch (dtype) {
    case 1:
      return static_cast<const float*>(data)[i];
    case 2:
      return static_cast<const uint8_t*>(data)[i];
    case 3:
      return static_cast<const int8_t*>(data)[i];
    case 5:
      return static_cast<const int16_t*>(data)[i];
    case 6:
      return static_cast<const int32_t*>(data)[i];
    case 7:
      return static_cast<double>(static_cast<const int64_t*>(data)[i]);
    case 9:
      return static_cast<const bool*>(data)[i] ? 1.0 : 0.0;
    default:
      return std::nan("");
  }
}

const char* dtype_name(int dtype) {
  switch (dtype) {
    case 1:
      return "float";
    case 2:
      return "uint8";
    case 3:
      return "int8";
    case 5:
      return "int16";
    case 6:
      return "int32";
    case 7:
      return "int64";
    case 9:
      return "bool";
    default:
      return "?";
  }
}

struct Capture {
  std::vector<std::string> order;  // first-seen order (the schedule)
  struct T {
    int dtype = 0;
    double scale = 0.0;
    std::vector<double> v;
  };
  std::map<std::string, T> t;
  static void tap(void* ctx, const char* name, int dtype, const void* data, size_t elements,
                  double scale) {
    auto* c = static_cast<Capture*>(ctx);
    auto [it, fresh] = c->t.try_emplace(name);
    if (fresh) c->order.emplace_back(name);
    T& x = it->second;
    x.dtype = dtype;
    x.scale = scale;
    x.v.resize(elements);
    // Integer codes with a scale are real = scale x code; integers without
    // one (indices, counts) and floats as they are.
    const double s = (dtype != 1 && scale > 0.0) ? scale : 1.0;
    for (size_t i = 0; i < elements; ++i) x.v[i] = s * element(dtype, data, i);
  }
};

// The float tensor a fixed-point tensor stands for: the same name, or the
// name before the boundary's suffix (x/q: x quantized; x/float: the float
// result a Slice of the pose gives before its quantization; x/int32, x/int16:
// widened, the same codes).
std::string float_name(const std::string& n, const Capture& f) {
  if (f.t.count(n) != 0) return n;
  for (const char* suffix : {"/q", "/float", "/int32", "/int16"}) {
    const size_t len = std::strlen(suffix);
    if (n.size() > len && n.compare(n.size() - len, len, suffix) == 0) {
      const std::string base = n.substr(0, n.size() - len);
      if (f.t.count(base) != 0) return base;
    }
  }
  return "";
}

struct Stat {
  std::string name, dtype;
  double scale = 0.0, range = 0.0, max_err = 0.0, sum_err = 0.0;
  size_t count = 0;
  int scenes = 0;
  bool matched = false;
  double mean_err() const { return count == 0 ? 0.0 : sum_err / static_cast<double>(count); }
  double rel_max() const { return range > 0.0 ? max_err / range : (max_err > 0.0 ? 1.0 : 0.0); }
  double rel_mean() const { return range > 0.0 ? mean_err() / range : 0.0; }
};

// Bounds (--check), from this report on the committed model (tests/golden/
// i2xtraj_rt_fixed_layers.md): about twice the worst measured, so noise
// passes and a lowering bug does not. The worst max error of a tensor is
// 24 % of its range (int8 tensors whose calibrated range is a percentile
// clip a few values: lane_graph_attn/w_v, lane_lane_edge_enc.0), the worst
// mean error 0.52 % of its range (int8 spatial.0/MatMul); the GATv2 mask bug
// this report found put 100 % max and 1.6 % mean into the first attention's
// output (and 13575 % into the mask). The outputs: twice the fake-quantized
// model's golden numbers in quant_report.md (2.8 cm mean, 5.4 cm last step)
// and quant's probability budget 0.05.
constexpr double kDivergedFraction = 0.5;  // max error / range
constexpr double kMeanFraction = 0.01;     // mean error / range
constexpr double kMeanMetres = 0.056;
constexpr double kLastMetres = 0.108;
constexpr double kProbability = 0.05;

}  // namespace

int main(int argc, char** argv) {
  std::string out_path;
  bool check = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc) {
      out_path = argv[++i];
    } else if (a == "--check") {
      check = true;
    } else {
      std::fprintf(stderr, "usage: %s --out report.md [--check]\n", argv[0]);
      return 2;
    }
  }
  auto flt = std::make_unique<FloatTaps>();
  auto fixed = std::make_unique<FixedTaps>();
  auto float_scratch = std::make_unique<FloatTaps::Workspace>();
  auto fixed_scratch = std::make_unique<FixedTaps::Workspace>();
  std::map<std::string, Stat> stats;
  std::vector<std::string> order;
  i2x::golden::OutputError outputs;
  const auto dirs = i2x::golden::scenes();
  for (const auto& dir : dirs) {
    const i2x::golden::Scene s = i2x::golden::read_scene<FloatTaps>(dir);
    Capture cf, cq;
    flt->set_tap(&Capture::tap, &cf);
    fixed->set_tap(&Capture::tap, &cq);
    const auto rf = i2x::golden::run(*flt, float_scratch->bytes, s, i2x::golden::run_plainly);
    const auto rq = i2x::golden::run(*fixed, fixed_scratch->bytes, s, i2x::golden::run_plainly);
    outputs.add(rq, rf, s.agents);
    // The graph inputs as the float model reads them (the fixed model's x/q
    // is their boundary quantization).
    const std::pair<const char*, const std::vector<float>*> inputs[] = {
        {"lane_attr", &s.lane_attr},           {"lane_nbr_edge", &s.lane_nbr_edge},
        {"lane_nbr_mask", &s.lane_nbr_mask},   {"light_dir", &s.light_dir},
        {"mode_bounds", &s.mode_bounds},       {"agent_feat", &s.agent_feat},
        {"agent_mask", &s.agent_mask},         {"hist_edge", &s.hist_edge},
        {"agent_nbr_edge", &s.agent_nbr_edge}, {"agent_nbr_mask", &s.agent_nbr_mask},
        {"lane_edge", &s.lane_edge},           {"lane_edge_mask", &s.lane_edge_mask},
        {"light_edge", &s.light_edge},         {"light_time", &s.light_time},
        {"light_mask", &s.light_mask},         {"agent_pose", &s.agent_pose}};
    for (const auto& [name, v] : inputs) {
      Capture::T& t = cf.t[name];
      t.dtype = 1;
      t.v.assign(v->begin(), v->end());
    }
    // Tensors after mode_order in the schedule follow its permutation (the
    // Gathers by mode_order): in a scene whose order differs (two nearly
    // equal scene probabilities swapped) they compare different modes, so
    // they are compared only on the scenes whose order agrees.
    const bool reordered = rq.mode_order != rf.mode_order;
    bool after_order = false;
    for (const std::string& n : cq.order) {
      if (n == "mode_order") after_order = true;
      if (after_order && reordered) continue;
      auto [it, fresh] = stats.try_emplace(n);
      Stat& st = it->second;
      if (fresh) order.push_back(n);
      const Capture::T& q = cq.t.at(n);
      st.name = n;
      st.dtype = dtype_name(q.dtype);
      st.scale = q.scale;
      const std::string fn = float_name(n, cf);
      if (fn.empty() || cf.t.at(fn).v.size() != q.v.size()) continue;
      st.matched = true;
      const auto& f = cf.t.at(fn).v;
      for (size_t i = 0; i < f.size(); ++i) {
        st.range = std::max(st.range, std::fabs(f[i]));
        const double e = std::fabs(q.v[i] - f[i]);
        st.max_err = std::max(st.max_err, e);
        st.sum_err += e;
      }
      st.count += f.size();
      ++st.scenes;
    }
  }
  const Stat* first = nullptr;
  int failures = 0;
  for (const std::string& n : order) {
    const Stat& st = stats.at(n);
    const bool bad =
        st.matched && (st.rel_max() >= kDivergedFraction || st.rel_mean() >= kMeanFraction);
    if (first == nullptr && bad) first = &st;
    if (check && (bad || !st.matched)) {
      std::fprintf(stderr, "FAIL %s: %s\n", n.c_str(),
                   st.matched ? "error beyond the bounds" : "no float tensor to compare with");
      ++failures;
    }
  }
  std::string r;
  char line[2048];
  std::snprintf(line, sizeof(line),
                "# I2XTraj-RT fixed point vs float, layer by layer\n\n"
                "Generated by `i2xtraj_rt_fixed_layer_report --out <file>` (tests/golden/): the "
                "float and fixed-point models generated with `i2x-codegen --taps` on the %zu "
                "golden scenes (N_max %" PRId64
                ", padding rows included).\n\n"
                "Outputs (present agents, interval order): mean position error %.4f m, last step "
                "%.4f m, worst %.3f m, worst mode probability (agent and scene) %.4f; mode order "
                "differs in %zu scenes, the largest float gap between two scene probabilities "
                "ordered the other way %.4f.\n\n",
                dirs.size(), FloatTaps::kN_max, outputs.mean(), outputs.last(), outputs.worst,
                outputs.worst_prob, outputs.reordered, outputs.swap_gap);
  r += line;
  if (first != nullptr) {
    std::snprintf(line, sizeof(line),
                  "First tensor with a max error >= %.0f %% or a mean error >= %.0f %% of its "
                  "range: `%s`.\n\n",
                  100 * kDivergedFraction, 100 * kMeanFraction, first->name.c_str());
  } else {
    std::snprintf(line, sizeof(line),
                  "No tensor has a max error >= %.0f %% or a mean error >= %.0f %% of its range "
                  "(the --check bounds; outputs: %.3f m mean, %.3f m last step, %.2f probability)."
                  "\n\n",
                  100 * kDivergedFraction, 100 * kMeanFraction, kMeanMetres, kLastMetres,
                  kProbability);
  }
  r += line;
  r += "Tensors after `mode_order` in the schedule follow its permutation: they are compared "
       "on the scenes whose mode order agrees (column scenes).\n\n";
  r +=
      "| # | tensor | storage | scale | scenes | range | max err | mean err | max / range | mean / "
      "range | mean err / scale |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
  int index = 0;
  for (const std::string& n : order) {
    const Stat& st = stats.at(n);
    ++index;
    if (!st.matched) {
      std::snprintf(line, sizeof(line),
                    "| %d | `%s` | %s | %.3g | | | | | | | (no float tensor) |\n", index, n.c_str(),
                    st.dtype.c_str(), st.scale);
    } else {
      std::snprintf(
          line, sizeof(line),
          "| %d | `%s` | %s | %.3g | %d | %.4g | %.4g | %.4g | %.2f %% | %.3f %% | %.2f |\n", index,
          n.c_str(), st.dtype.c_str(), st.scale, st.scenes, st.range, st.max_err, st.mean_err(),
          100 * st.rel_max(), 100 * st.rel_mean(), st.scale > 0.0 ? st.mean_err() / st.scale : 0.0);
    }
    r += line;
  }
  if (!out_path.empty()) {
    std::ofstream out(out_path);
    out << r;
    if (!out) {
      std::fprintf(stderr, "cannot write %s\n", out_path.c_str());
      return 2;
    }
  }
  std::printf(
      "fixed vs float: mean %.4f m, last step %.4f m, worst prob %.4f; first diverged: %s\n",
      outputs.mean(), outputs.last(), outputs.worst_prob,
      first != nullptr ? first->name.c_str() : "none");
  if (check) {
    if (outputs.mean() > kMeanMetres || outputs.last() > kLastMetres ||
        outputs.worst_prob > kProbability) {
      std::fprintf(stderr,
                   "FAIL outputs beyond %.3f m mean / %.3f m last step / %.2f probability\n",
                   kMeanMetres, kLastMetres, kProbability);
      ++failures;
    }
    if (order.size() < 200) {  // the committed graph taps 265: a check of nothing fails
      std::fprintf(stderr, "FAIL only %zu tensors tapped\n", order.size());
      ++failures;
    }
    if (failures > 0) return 1;
  }
  return 0;
}
