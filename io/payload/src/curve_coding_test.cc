// The Curve path coding: the error bound on any path (random walks, zig-zags,
// huge jumps), malformed streams rejected, and the encoder's priority rules
// with it.
#include "curve_coding.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "i2x/payload/prediction_encoder.h"
#include "i2x/payload/prediction_receiver.h"
#include "prediction_generated.h"
#include "test_frames.h"

namespace i2x::payload {
namespace {

constexpr int kModes = 6, kSteps = 50;

EncoderConfig curve_config(float resolution_m) {
  EncoderConfig c;
  c.coding = PathCoding::kCurve;
  c.resolution_m = resolution_m;
  c.cycle_byte_budget = kMaxFragments * c.mtu;
  return c;
}

std::map<uint32_t, ReceivedAgent> decode_all(const PredictionEncoder& encoder) {
  std::map<uint32_t, ReceivedAgent> got;
  PredictionReceiver receiver({}, [&](const ReceivedCycle& c) {
    for (const ReceivedAgent& a : c.agents) got[a.track_id] = a;
  });
  for (int f = 0; f < encoder.fragment_count(); ++f) {
    EXPECT_EQ(receiver.accept(encoder.fragment(f), 0), FragmentStatus::kAccepted);
  }
  return got;
}

// Every point of every received mode within half a unit per axis of its input.
double max_axis_error(const std::vector<AgentPrediction>& sent,
                      const std::map<uint32_t, ReceivedAgent>& got) {
  double worst = 0.0;
  for (const AgentPrediction& a : sent) {
    const ReceivedAgent& r = got.at(a.track_id);
    EXPECT_EQ(r.num_modes, kModes);
    for (int m = 0; m < r.num_modes; ++m) {
      const ReceivedMode& rm = r.modes[static_cast<size_t>(m)];
      EXPECT_EQ(rm.num_points, kSteps);
      for (int j = 0; j < rm.num_points; ++j) {
        const Point& p = a.modes[static_cast<size_t>(rm.scene)].points[static_cast<size_t>(j)];
        const Point& q = rm.points[static_cast<size_t>(j)];
        worst = std::max({worst, std::fabs(double{p.x} - q.x), std::fabs(double{p.y} - q.y)});
      }
    }
  }
  return worst;
}

enum class Shape { kRandomWalk, kZigZag, kJumps, kSmooth };

std::vector<AgentPrediction> agents_shaped(Shape shape, int count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<AgentPrediction> agents(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i) {
    AgentPrediction& a = agents[static_cast<size_t>(i)];
    a.track_id = static_cast<uint32_t>(i + 1);
    a.pose.position = {200.0f * u(rng), 200.0f * u(rng)};
    for (int m = 0; m < kModes; ++m) {
      ModePrediction& mode = a.modes[static_cast<size_t>(m)];
      mode.probability = 0.5f + 0.5f * u(rng);
      Point p = a.pose.position;
      const Point v{10.0f * u(rng), 10.0f * u(rng)};
      for (int j = 0; j < kSteps; ++j) {
        const float t = 0.1f * static_cast<float>(j + 1);
        switch (shape) {
          case Shape::kRandomWalk:
            p = {p.x + 2.0f * u(rng), p.y + 2.0f * u(rng)};
            break;
          case Shape::kZigZag:  // +-0.4 m every step around a straight line
            p = {a.pose.position.x + v.x * t + ((j % 2) != 0 ? 0.4f : -0.4f),
                 a.pose.position.y + v.y * t - ((j % 2) != 0 ? 0.4f : -0.4f)};
            break;
          case Shape::kJumps:  // a kilometre away and back
            p = {a.pose.position.x + ((j % 7) == 3 ? 1000.0f * u(rng) : v.x * t),
                 a.pose.position.y + ((j % 11) == 5 ? -3000.0f : v.y * t)};
            break;
          case Shape::kSmooth:
            p = {a.pose.position.x + v.x * t + 0.3f * t * t, a.pose.position.y + v.y * t};
            break;
        }
        mode.points[static_cast<size_t>(j)] = p;
      }
    }
  }
  return agents;
}

TEST(CurveCoding, ErrorWithinHalfAUnitOnAnyPath) {
  for (const float resolution : {0.01f, 0.1f, 0.14f, 1.0f}) {
    for (const Shape shape : {Shape::kRandomWalk, Shape::kZigZag, Shape::kJumps, Shape::kSmooth}) {
      const auto agents = agents_shaped(shape, 12, static_cast<uint32_t>(shape) + 7);
      EncoderConfig config = curve_config(resolution);
      config.mtu = 8000;  // a 1 cm random walk takes about 1 kB an agent
      config.cycle_byte_budget = kMaxFragments * config.mtu;
      PredictionEncoder encoder(config);
      EncodeStats stats;
      ASSERT_EQ(encoder.encode(testing::example_frame(agents, nullptr, 1, kModes), &stats),
                EncodeError::kOk);
      ASSERT_EQ(stats.agents_sent, 12) << "shape " << static_cast<int>(shape);
      ASSERT_EQ(stats.agents_at_level[0], 12);
      // Seeds for payload_receiver_fuzz (README, "Fuzzing"); it takes <= 4 kB.
      if (const char* dir = std::getenv("I2X_WRITE_FUZZ_SEEDS");
          dir != nullptr && resolution == 0.1f && encoder.fragment(0).size() <= 4096) {
        std::ofstream(std::string(dir) + "/curve_shape_" + std::to_string(static_cast<int>(shape)),
                      std::ios::binary)
            .write(reinterpret_cast<const char*>(encoder.fragment(0).data()),
                   static_cast<std::streamsize>(encoder.fragment(0).size()));
      }
      // Half a unit, plus float rounding of positions of a few hundred metres.
      EXPECT_LE(max_axis_error(agents, decode_all(encoder)), resolution / 2 + 1e-4)
          << "shape " << static_cast<int>(shape) << " at " << resolution << " m";
    }
  }
}

TEST(CurveCoding, SmoothPathsCostFarLessThanNoisyOnes) {
  const auto size = [](Shape shape) {
    PredictionEncoder encoder(curve_config(0.1f));
    EncodeStats stats;
    const auto agents = agents_shaped(shape, 8, 3);
    EXPECT_EQ(encoder.encode(testing::example_frame(agents, nullptr, 1, kModes), &stats),
              EncodeError::kOk);
    return stats.bytes;
  };
  EXPECT_LT(size(Shape::kSmooth) * 3, size(Shape::kRandomWalk));
  // A regular zig-zag is learnt by the coder's sign and magnitude contexts.
  EXPECT_LT(size(Shape::kZigZag), size(Shape::kRandomWalk));
}

TEST(CurveCoding, NonFiniteAgentsAreCountedAndOthersSent) {
  auto agents = agents_shaped(Shape::kSmooth, 4, 1);
  agents[1].modes[3].points[20].y = std::numeric_limits<float>::quiet_NaN();
  agents[2].modes[0].points[0].x = std::numeric_limits<float>::infinity();
  PredictionEncoder encoder(curve_config(0.1f));
  EncodeStats stats;
  ASSERT_EQ(encoder.encode(testing::example_frame(agents, nullptr, 1, kModes), &stats),
            EncodeError::kOk);
  EXPECT_EQ(stats.agents_invalid, 2);
  EXPECT_EQ(stats.agents_sent, 2);
  const auto got = decode_all(encoder);
  EXPECT_TRUE(got.contains(agents[0].track_id));
  EXPECT_TRUE(got.contains(agents[3].track_id));
}

TEST(CurveCoding, BudgetKeepsNearestAgentsInMostDetailAndPacksFragments) {
  const auto agents = testing::example_agents(60, kModes, kSteps, 0.1f);
  EncoderConfig config = curve_config(0.1f);
  config.cycle_byte_budget = 6 * config.mtu;
  PredictionEncoder encoder(config);
  EncodeStats stats;
  ASSERT_EQ(encoder.encode(testing::example_frame(agents, nullptr, 1, kModes), &stats),
            EncodeError::kOk);
  EXPECT_LE(stats.bytes, config.cycle_byte_budget);
  EXPECT_GT(stats.agents_sent, 3 * stats.fragments);  // several agents a fragment
  EXPECT_GT(stats.agents_at_level[0], 0);
  const auto got = decode_all(encoder);
  // Priority: example agents are sorted by distance; detail never grows with it
  // and nobody is sent after a nearer agent was dropped.
  int previous_modes = kMaxModes, previous_points = kMaxFutureSteps;
  bool dropped = false;
  for (const AgentPrediction& a : agents) {
    const auto it = got.find(a.track_id);
    if (it == got.end()) {
      dropped = true;
      continue;
    }
    EXPECT_FALSE(dropped) << a.track_id;
    EXPECT_LE(it->second.num_modes, previous_modes);
    EXPECT_LE(it->second.modes[0].num_points, previous_points);
    previous_modes = it->second.num_modes;
    previous_points = it->second.modes[0].num_points;
  }
  EXPECT_EQ(stats.agents_sent + stats.agents_dropped, 60);
}

// One agent's stream, and its decoding context.
std::vector<uint8_t> one_stream(curve::DecodeContext* ctx) {
  const auto agents = agents_shaped(Shape::kRandomWalk, 1, 5);
  curve::AgentInput in;
  in.origin_x_mm = int64_t{std::lround(agents[0].pose.position.x * 100.0f)} * 10;
  in.origin_y_mm = int64_t{std::lround(agents[0].pose.position.y * 100.0f)} * 10;
  in.n_points = kSteps;
  in.n_modes = kModes;
  for (int m = 0; m < kModes; ++m) {
    in.modes[static_cast<size_t>(m)] = {m, 200,
                                        agents[0].modes[static_cast<size_t>(m)].points.data(), 1};
  }
  std::array<uint8_t, curve::kMaxBytes> buffer{};
  const size_t n = curve::encode_agent(in, buffer);
  *ctx = {in.origin_x_mm, in.origin_y_mm, 100, kSteps, kModes};
  return {buffer.begin(), buffer.begin() + static_cast<std::ptrdiff_t>(n)};
}

TEST(CurveCoding, TruncatedExtendedOrCorruptStreamsAreRejected) {
  curve::DecodeContext ctx;
  const std::vector<uint8_t> good = one_stream(&ctx);
  ASSERT_GT(good.size(), 50u);
  ReceivedAgent out;
  ASSERT_TRUE(curve::decode_agent(good, ctx, &out));
  EXPECT_EQ(out.num_modes, kModes);
  for (size_t n = 0; n < good.size(); ++n) {
    EXPECT_FALSE(curve::decode_agent({good.data(), n}, ctx, nullptr)) << "truncated to " << n;
  }
  std::vector<uint8_t> longer = good;
  longer.push_back(0x5A);
  EXPECT_FALSE(curve::decode_agent(longer, ctx, nullptr));
  // Fewer scenes or a shorter horizon than the stream claims.
  EXPECT_FALSE(curve::decode_agent(good, {ctx.origin_x_mm, ctx.origin_y_mm, 100, 49, 6}, nullptr));
  EXPECT_FALSE(curve::decode_agent(good, {ctx.origin_x_mm, ctx.origin_y_mm, 100, 50, 5}, nullptr));
  // Random bytes and flipped bits: rejected or decoded, never out of bounds
  // (ASan/UBSan presets and the fuzzer check the "never").
  std::mt19937 rng(9);
  int rejected = 0;
  for (int i = 0; i < 2000; ++i) {
    std::vector<uint8_t> bad = good;
    bad[rng() % bad.size()] ^= static_cast<uint8_t>(1u << (rng() % 8));
    rejected += curve::decode_agent(bad, ctx, &out) ? 0 : 1;
  }
  EXPECT_GT(rejected, 1000);
}

TEST(CurveCoding, ReceiverCountsAMalformedStreamAndKeepsTheOtherFragments) {
  const auto agents = agents_shaped(Shape::kSmooth, 1, 2);
  PredictionEncoder encoder(curve_config(0.1f));
  ASSERT_EQ(encoder.encode(testing::example_frame(agents, nullptr, 1, kModes), nullptr),
            EncodeError::kOk);
  std::vector<uint8_t> bytes(encoder.fragment(0).begin(), encoder.fragment(0).end());
  auto* p = fb::GetMutablePrediction(bytes.data());
  ASSERT_EQ(p->path_coding(), fb::PathCoding::Curve);
  ASSERT_EQ(p->agents(), nullptr);
  auto* paths = p->mutable_agent_records();  // one agent: its stream ends the records
  ASSERT_NE(paths, nullptr);
  paths->Mutate(paths->size() - 1, static_cast<uint8_t>(paths->Get(paths->size() - 1) ^ 0xFF));
  PredictionReceiver receiver({}, nullptr);
  EXPECT_EQ(receiver.accept(bytes, 0), FragmentStatus::kOutOfRange);
  EXPECT_EQ(receiver.counters().of(FragmentStatus::kOutOfRange), 1u);
  EXPECT_EQ(receiver.accept(encoder.fragment(0), 0), FragmentStatus::kAccepted);
}

TEST(CurveCoding, IntegerCurveMatchesItsDefinition) {
  EXPECT_EQ(curve::div_round(5, 2), 3);
  EXPECT_EQ(curve::div_round(-5, 2), -2);  // half up
  EXPECT_EQ(curve::div_round(-7, 2), -3);
  EXPECT_EQ(curve::scale_round(-7, 3, 100), -233);  // -233.3
  EXPECT_EQ(curve::scale_round(-5, 2, 1), -2);      // -2.5 half up
  // The largest curve: 2^31 units of 65.535 m at n^d = 80^3.
  const int64_t big = (int64_t{1} << 31) * 512000 + 255999;
  EXPECT_EQ(curve::scale_round(big, 512000, 65535), (int64_t{1} << 31) * 65535 + 32767);
  const std::array<int64_t, 4> c{0, 30, 60, 90};  // a straight line: 90 units at j = n
  for (int j = 1; j <= 50; ++j) {
    EXPECT_EQ(curve::bezier_mm(c, 3, j, 50, 100), curve::div_round(9000 * j, 50));
  }
}

}  // namespace
}  // namespace i2x::payload
