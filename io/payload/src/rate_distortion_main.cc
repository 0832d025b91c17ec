// payload-rate-distortion: bytes per agent and reconstruction error of every
// path coding, on model outputs in the golden-file layout (the exporter's
// models/i2xtraj-rt/golden, or `i2x-rsu replay --dump-inputs DIR
// --dump-cycles ...`). Each scene or cycle goes through the real encoder
// (fragments, MTU, header and all) and the verifying receiver; the error is
// measured on every point against the model's float output. Prints the
// Markdown table of io/payload/README.md.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "golden_predictions.h"
#include "i2x/payload/prediction_encoder.h"
#include "i2x/payload/prediction_receiver.h"

namespace fs = std::filesystem;
using namespace i2x::payload;

namespace {

constexpr int kModes = testing::kGoldenModes;
using Scene = testing::GoldenPredictions;

// A golden scene (info.json) or a dumped cycle (cycle.json); false if neither.
bool load_scene(const fs::path& dir, Scene* s) { return testing::load_golden_predictions(dir, s); }

struct Result {
  size_t scenes = 0, agents = 0, bytes = 0, fragments = 0, points = 0, not_at_l0 = 0, lost = 0;
  double max_error = 0.0, sum_error = 0.0, max_probability_error = 0.0;
};

void run(const Scene& scene, const EncoderConfig& config, Result* r) {
  PredictionEncoder encoder(config);
  PredictionFrame frame;
  frame.scene_probabilities = scene.scene_probabilities;
  frame.agents = scene.agents;
  frame.cycle = static_cast<uint32_t>(r->scenes);
  EncodeStats stats;
  if (encoder.encode(frame, &stats) != EncodeError::kOk) {
    r->lost += scene.agents.size();
    return;
  }
  std::map<uint32_t, ReceivedAgent> got;
  PredictionReceiver receiver({}, [&](const ReceivedCycle& c) {
    for (const ReceivedAgent& a : c.agents) got[a.track_id] = a;
  });
  for (int f = 0; f < encoder.fragment_count(); ++f) receiver.accept(encoder.fragment(f), 0);
  for (const AgentPrediction& a : scene.agents) {
    const auto it = got.find(a.track_id);
    if (it == got.end() || it->second.num_modes != kModes || it->second.modes[0].stride != 1) {
      ++r->lost;
      continue;
    }
    for (int m = 0; m < it->second.num_modes; ++m) {
      const ReceivedMode& rm = it->second.modes[static_cast<size_t>(m)];
      const ModePrediction& sent = a.modes[static_cast<size_t>(rm.scene)];
      r->max_probability_error = std::max(
          r->max_probability_error, std::fabs(double{rm.probability} - double{sent.probability}));
      for (int j = 0; j < rm.num_points; ++j) {
        const Point& p = sent.points[static_cast<size_t>(j)];
        const Point& q = rm.points[static_cast<size_t>(j)];
        const double e = std::hypot(double{p.x} - q.x, double{p.y} - q.y);
        r->max_error = std::max(r->max_error, e);
        r->sum_error += e;
        ++r->points;
      }
    }
  }
  r->not_at_l0 += scene.agents.size() - static_cast<size_t>(stats.agents_at_level[0]);
  r->scenes += 1;
  r->agents += scene.agents.size();
  r->bytes += stats.bytes;
  r->fragments += static_cast<size_t>(stats.fragments);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Bytes per agent and reconstruction error of each payload coding"};
  std::vector<std::string> sets;
  std::vector<int> resolutions_mm{100, 120, 140};
  size_t mtu = 1200;
  app.add_option("sets", sets, "NAME=DIR: DIR holds scene_*/ or cycle_*/ folders")->required();
  app.add_option("--resolutions-mm", resolutions_mm, "Curve resolutions to measure");
  app.add_option("--mtu", mtu, "Fragment size");
  CLI11_PARSE(app, argc, argv);

  std::printf(
      "| data | coding | resolution | bytes/agent on air | agents/fragment | max error | mean "
      "error | max probability error |\n|---|---|---|---|---|---|---|---|\n");
  for (const std::string& set : sets) {
    const auto eq = set.find('=');
    const std::string name = eq == std::string::npos ? set : set.substr(0, eq);
    const fs::path dir = eq == std::string::npos ? set : set.substr(eq + 1);
    std::vector<fs::path> folders;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.is_directory()) folders.push_back(e.path());
    }
    std::sort(folders.begin(), folders.end());
    std::vector<Scene> scenes;
    for (const fs::path& f : folders) {
      Scene s;
      if (load_scene(f, &s) && !s.agents.empty()) scenes.push_back(std::move(s));
    }
    std::vector<std::pair<PathCoding, int>> codings{{PathCoding::kModes, 100}};
    for (const int r : resolutions_mm) codings.emplace_back(PathCoding::kCurve, r);
    for (const auto& [coding, res_mm] : codings) {
      EncoderConfig config;  // K = 6, T_f = 50, dt 0.1 s
      config.coding = coding;
      config.resolution_m = static_cast<float>(res_mm) / 1000.0f;
      config.mtu = mtu;
      config.cycle_byte_budget = kMaxFragments * mtu;  // no thinning: every agent at L0
      Result r;
      for (const Scene& s : scenes) run(s, config, &r);
      const double agents = static_cast<double>(std::max<size_t>(r.agents, 1));
      std::printf(
          "| %s (%zu %s, %zu agents) | `%s` | %.2f m | %.0f | %.1f | %.4f m | %.4f m | %.4f |\n",
          name.c_str(), r.scenes, "frames", r.agents, path_coding_name(coding), res_mm / 1000.0,
          static_cast<double>(r.bytes) / agents,
          agents / static_cast<double>(std::max<size_t>(r.fragments, 1)), r.max_error,
          r.sum_error / static_cast<double>(std::max<size_t>(r.points, 1)),
          r.max_probability_error);
      if (r.lost != 0 || r.not_at_l0 != 0) {
        std::printf("<!-- %zu agents lost, %zu not at full detail -->\n", r.lost, r.not_at_l0);
      }
    }
  }
  return 0;
}
