// Bytes per agent and reconstruction error of the encoder on real motion.
//
// No model exists yet, so the "predictions" are futures cut from real
// recordings: SinD pedestrians (metres) and VTP-TL vehicles (pixels, scaled by
// an assumed kVtpMetresPerPixel at an assumed 10 Hz). Mode 0 of an agent is
// its own recorded future; modes 1..5 are other recorded futures moved to
// start at the agent's position, so every path has real shape. Rerun on model
// output once the model lands. Print the numbers with:
//   build/host-release/io/payload/payload_test --gtest_filter='RealMotion*'
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "i2x/payload/prediction_encoder.h"
#include "i2x/payload/prediction_receiver.h"
#include "test_frames.h"

namespace i2x::payload {
namespace {

constexpr int kModes = 6;
constexpr int kSteps = 50;
// Assumed: a DJI drone at 70-120 m over a crossroad; no scale is published.
constexpr float kVtpMetresPerPixel = 0.1f;

struct Track {
  AgentType type = AgentType::kUnknown;
  std::vector<int> frames;
  std::vector<Point> positions;
};

// A recorded window: the position "now" and the kSteps positions after it.
struct Window {
  AgentType type;
  uint32_t id;
  Point now;
  std::array<Point, kSteps> future;
};

std::vector<Window> windows_of(const std::map<std::string, Track>& tracks, int every) {
  std::vector<Window> out;
  uint32_t id = 1;
  for (const auto& [name, t] : tracks) {
    for (size_t i = 0; i + kSteps < t.frames.size(); i += static_cast<size_t>(every)) {
      if (t.frames[i + kSteps] - t.frames[i] != kSteps) continue;  // a gap: not consecutive
      Window w{t.type, id++, t.positions[i], {}};
      for (int s = 0; s < kSteps; ++s)
        w.future[static_cast<size_t>(s)] = t.positions[i + 1 + static_cast<size_t>(s)];
      out.push_back(w);
    }
  }
  return out;
}

std::vector<Window> sind_pedestrians() {
  std::map<std::string, Track> tracks;
  for (const char* rel : {"/sind/Changchun/changchun_pudong_507_009/Ped_smoothed_tracks.csv",
                          "/sind/Chongqing/6_22_NR_1/Ped_smoothed_tracks.csv"}) {
    std::ifstream in(std::string(I2X_SHARED_DATA) + rel);
    EXPECT_TRUE(in) << rel;
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) {
      std::istringstream row(line);
      std::string id, frame, ts, type, x, y;
      std::getline(row, id, ',');
      std::getline(row, frame, ',');
      std::getline(row, ts, ',');
      std::getline(row, type, ',');
      std::getline(row, x, ',');
      std::getline(row, y, ',');
      Track& t = tracks[std::string(rel) + id];
      t.type = AgentType::kPedestrian;
      t.frames.push_back(std::stoi(frame));
      t.positions.push_back({std::stof(x), std::stof(y)});
    }
  }
  return windows_of(tracks, 25);
}

std::vector<Window> vtp_vehicles() {
  std::map<std::string, Track> tracks;
  std::ifstream in(std::string(I2X_SHARED_DATA) + "/vtp-tl/DJI_0590_0.txt");
  EXPECT_TRUE(in);
  double frame, id, x, y, light, u1, u2, state, elapsed;
  while (in >> frame >> id >> x >> y >> light >> u1 >> u2 >> state >> elapsed) {
    Track& t = tracks[std::to_string(static_cast<int>(id))];
    t.type = AgentType::kCar;
    t.frames.push_back(static_cast<int>(frame));
    t.positions.push_back(
        {static_cast<float>(x) * kVtpMetresPerPixel, static_cast<float>(y) * kVtpMetresPerPixel});
  }
  for (auto& [name, t] : tracks) {  // rows are by frame; tracks need time order
    std::vector<size_t> idx(t.frames.size());
    for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
    std::sort(idx.begin(), idx.end(),
              [&](size_t a, size_t b) { return t.frames[a] < t.frames[b]; });
    Track sorted{t.type, {}, {}};
    for (size_t i : idx) {
      sorted.frames.push_back(t.frames[i]);
      sorted.positions.push_back(t.positions[i]);
    }
    t = sorted;
  }
  return windows_of(tracks, 10);
}

AgentPrediction agent_from(const std::vector<Window>& windows, size_t i) {
  const Window& w = windows[i];
  AgentPrediction a;
  a.track_id = w.id;
  a.type = w.type;
  a.pose.position = w.now;
  const Point d{w.future[0].x - w.now.x, w.future[0].y - w.now.y};
  a.pose.heading_rad = std::atan2(d.y, d.x);
  a.pose.speed_m_s = std::hypot(d.x, d.y) / 0.1f;
  for (int k = 0; k < kModes; ++k) {
    // Mode k: the future of window i + 7k, moved to start here.
    const Window& other = windows[(i + 7 * static_cast<size_t>(k)) % windows.size()];
    ModePrediction& m = a.modes[static_cast<size_t>(k)];
    m.probability = k == 0 ? 0.5f : 0.1f;
    for (int s = 0; s < kSteps; ++s) {
      m.points[static_cast<size_t>(s)] = {
          w.now.x + other.future[static_cast<size_t>(s)].x - other.now.x,
          w.now.y + other.future[static_cast<size_t>(s)].y - other.now.y};
    }
  }
  return a;
}

struct Measured {
  size_t agents = 0;
  size_t bytes = 0;
  int fragments = 0;
  double max_error_m = 0.0;
  double sum_error_m = 0.0;
  size_t points = 0;
  std::vector<std::vector<uint8_t>> first_fragments;  // fragments 0 and 1 of cycle 0
};

// Encodes the windows 32 agents per cycle at full detail and decodes them.
Measured measure(const std::vector<Window>& windows, const char* seed_prefix,
                 PathCoding coding = PathCoding::kModes) {
  Measured r;
  std::vector<AgentPrediction> agents;
  EncoderConfig config;
  config.coding = coding;
  config.cycle_byte_budget = kMaxFragments * config.mtu;
  PredictionEncoder encoder(config);
  std::map<uint32_t, const AgentPrediction*> by_id;
  // Four signal groups ride in every fragment, as they would at a real crossing.
  const io::SignalSnapshot signal = testing::example_signal();
  PredictionReceiver receiver({.max_agents = 64}, [&](const ReceivedCycle& c) {
    EXPECT_TRUE(c.complete);
    for (const ReceivedAgent& got : c.agents) {
      const AgentPrediction& want = *by_id.at(got.track_id);
      EXPECT_EQ(got.num_modes, kModes);
      for (int m = 0; m < got.num_modes; ++m) {
        const ReceivedMode& mode = got.modes[static_cast<size_t>(m)];
        for (int j = 0; j < mode.num_points; ++j) {
          const Point& w =
              want.modes[static_cast<size_t>(mode.scene)].points[static_cast<size_t>(j)];
          const Point& h = mode.points[static_cast<size_t>(j)];
          const double e = std::hypot(double{h.x} - w.x, double{h.y} - w.y);
          r.max_error_m = std::max(r.max_error_m, e);
          r.sum_error_m += e;
          ++r.points;
        }
      }
    }
  });
  const char* seed_dir = std::getenv("I2X_WRITE_FUZZ_SEEDS");
  uint32_t cycle = 0;
  for (size_t begin = 0; begin + 32 <= windows.size(); begin += 32, ++cycle) {
    agents.clear();
    for (size_t i = begin; i < begin + 32; ++i) agents.push_back(agent_from(windows, i));
    by_id.clear();
    for (const auto& a : agents) by_id[a.track_id] = &a;
    PredictionFrame frame;
    frame.cycle = cycle;
    frame.scene_probabilities = {0.5f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f};
    frame.agents = agents;
    frame.signal = &signal;
    EncodeStats stats;
    EXPECT_EQ(encoder.encode(frame, &stats), EncodeError::kOk);
    EXPECT_EQ(stats.agents_sent, 32);
    EXPECT_EQ(stats.agents_at_level[0], 32);
    r.agents += static_cast<size_t>(stats.agents_sent);
    r.bytes += stats.bytes;
    r.fragments += stats.fragments;
    for (int f = 0; f < encoder.fragment_count(); ++f) {
      EXPECT_EQ(receiver.accept(encoder.fragment(f), 0), FragmentStatus::kAccepted);
      if (cycle == 0 && f < 2) {
        r.first_fragments.emplace_back(encoder.fragment(f).begin(), encoder.fragment(f).end());
      }
      if (seed_dir != nullptr && cycle == 0 && f < 2) {
        std::ofstream(std::filesystem::path(seed_dir) /
                          (std::string(seed_prefix) + "_fragment_" + std::to_string(f)),
                      std::ios::binary)
            .write(reinterpret_cast<const char*>(encoder.fragment(f).data()),
                   static_cast<std::streamsize>(encoder.fragment(f).size()));
      }
    }
  }
  return r;
}

void report(const char* what, const Measured& m, double metres_per_unit) {
  std::printf(
      "[real motion] %s: %zu agents (K=%d, T_f=%d, 0.1 m resolution): %.1f bytes/agent on air "
      "(%d fragments of <= 1200 B), reconstruction error max %.4f m mean %.4f m",
      what, m.agents, kModes, kSteps, static_cast<double>(m.bytes) / static_cast<double>(m.agents),
      m.fragments, m.max_error_m, m.sum_error_m / static_cast<double>(m.points));
  if (metres_per_unit != 1.0) {
    std::printf(" (= max %.3f px mean %.3f px at an assumed %.2f m/px)",
                m.max_error_m / metres_per_unit,
                m.sum_error_m / static_cast<double>(m.points) / metres_per_unit, metres_per_unit);
  }
  std::printf("\n");
}

// Closed-loop deltas keep every point within half a unit on each axis.
const double kBound = 0.05 * std::sqrt(2.0) + 1e-4;

TEST(RealMotion, SindPedestrians) {
  const auto windows = sind_pedestrians();
  ASSERT_GE(windows.size(), 64u);
  const Measured m = measure(windows, "sind");
  report("SinD pedestrians", m, 1.0);
  EXPECT_LE(m.max_error_m, kBound);
  EXPECT_GT(m.sum_error_m / static_cast<double>(m.points), 0.0);  // quantised, not copied
}

// The fuzz seeds were written on x86-64 from these recordings; the same
// bytes from this build prove the wire format did not change and the encoder
// gives the same bits on every CPU (CI runs this under qemu-aarch64 too).
TEST(RealMotion, EncodingMatchesTheCommittedFragmentsBitForBit) {
  const Measured m = measure(sind_pedestrians(), "sind");
  ASSERT_EQ(m.first_fragments.size(), 2u);
  for (size_t f = 0; f < 2; ++f) {
    std::ifstream in(std::string(I2X_SOURCE_DIR) +
                         "/io/payload/payload_receiver_fuzz_corpus/sind_fragment_" +
                         std::to_string(f),
                     std::ios::binary);
    ASSERT_TRUE(in);
    const std::vector<uint8_t> committed((std::istreambuf_iterator<char>(in)), {});
    EXPECT_EQ(m.first_fragments[f], committed) << "fragment " << f;
  }
}

TEST(RealMotion, SindPedestriansCurve) {
  const Measured m = measure(sind_pedestrians(), "curve_sind", PathCoding::kCurve);
  report("SinD pedestrians, curve", m, 1.0);
  EXPECT_LE(m.max_error_m, kBound);
  EXPECT_GT(m.sum_error_m / static_cast<double>(m.points), 0.0);
}

// The Curve encoder fits in doubles with every rounding step written out
// (curve_fit.cc, built with -ffp-contract=off; a fused multiply-add only
// where it says so, on CPUs with FMA) and codes in integers: the same bits on
// every CPU with FMA.
TEST(RealMotion, CurveEncodingMatchesTheCommittedFragmentsBitForBit) {
  const Measured m = measure(sind_pedestrians(), "curve_sind", PathCoding::kCurve);
  ASSERT_GE(m.first_fragments.size(), 1u);
  for (size_t f = 0; f < m.first_fragments.size(); ++f) {
    std::ifstream in(std::string(I2X_SOURCE_DIR) +
                         "/io/payload/payload_receiver_fuzz_corpus/curve_sind_fragment_" +
                         std::to_string(f),
                     std::ios::binary);
    ASSERT_TRUE(in) << "fragment " << f;
    const std::vector<uint8_t> committed((std::istreambuf_iterator<char>(in)), {});
    EXPECT_EQ(m.first_fragments[f], committed) << "fragment " << f;
  }
}

TEST(RealMotion, VtpTlVehiclesCurve) {
  const auto windows = vtp_vehicles();
  const Measured m = measure(windows, "curve_vtp", PathCoding::kCurve);
  report("VTP-TL vehicles, curve", m, kVtpMetresPerPixel);
  EXPECT_LE(m.max_error_m, kBound);
}

TEST(RealMotion, VtpTlVehicles) {
  const auto windows = vtp_vehicles();
  ASSERT_GE(windows.size(), 64u);
  const Measured m = measure(windows, "vtp");
  report("VTP-TL vehicles", m, kVtpMetresPerPixel);
  EXPECT_LE(m.max_error_m, kBound);
}

}  // namespace
}  // namespace i2x::payload
