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

#include "curve_fit.h"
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

// The encoder's output is pinned to what it was before the fit and the
// planner were made cheaper (issue 16): FNV-1a over every fragment of
// random walks, noisy and smooth paths at 1, 10 and 14 cm, in budgets that
// send everything at L0, thin to every level, and drop. The value is the
// encoder before that change, run on these frames on x86-64-v3.
TEST(CurveCoding, EncoderOutputIsTheBytesItWasBeforeTheSpeedUp) {
  uint64_t h = 1469598103934665603ull;
  for (int shape = 0; shape < 3; ++shape) {
    std::mt19937 rng(40u + static_cast<uint32_t>(shape));
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    std::vector<AgentPrediction> agents(60);
    for (size_t i = 0; i < agents.size(); ++i) {
      AgentPrediction& a = agents[i];
      a.track_id = static_cast<uint32_t>(i + 1);
      a.pose.position = {200.0f * u(rng), 200.0f * u(rng)};
      for (ModePrediction& mode : std::span(a.modes).first(kModes)) {
        mode.probability = 0.5f + 0.5f * u(rng);
        Point p = a.pose.position;
        const Point v{10.0f * u(rng), 10.0f * u(rng)};
        for (int j = 0; j < kSteps; ++j) {
          const float t = 0.1f * static_cast<float>(j + 1);
          const Point o = a.pose.position;
          if (shape == 0) {
            p = {p.x + 2.0f * u(rng), p.y + 2.0f * u(rng)};
          } else if (shape == 1) {
            p = {o.x + v.x * t + 0.3f * u(rng), o.y + v.y * t + 0.3f * u(rng)};
          } else {
            p = {o.x + v.x * t + 0.3f * t * t, o.y + v.y * t};
          }
          mode.points[static_cast<size_t>(j)] = p;
        }
      }
    }
    for (const int res_mm : {10, 100, 140}) {
      for (const int budget : {64, 8, 2}) {
        EncoderConfig c;
        c.coding = PathCoding::kCurve;
        c.resolution_m = static_cast<float>(res_mm) / 1000.0f;
        c.cycle_byte_budget = static_cast<size_t>(budget) * c.mtu;
        PredictionEncoder encoder(c);
        PredictionFrame f;
        f.cycle = 3;
        f.agents = agents;
        ASSERT_EQ(encoder.encode(f, nullptr), EncodeError::kOk);
        for (int i = 0; i < encoder.fragment_count(); ++i) {
          for (const uint8_t b : encoder.fragment(i)) h = (h ^ b) * 1099511628211ull;
          h = (h ^ 0xFF) * 1099511628211ull;
        }
      }
    }
  }
  EXPECT_EQ(h, 0x9405155d7f9228c6ull);
}

curve::AgentInput agent_input(const AgentPrediction& a, int n_modes, int stride, int n_points,
                              int resolution_mm) {
  curve::AgentInput in;
  in.origin_x_mm = int64_t{std::lround(a.pose.position.x * 100.0f)} * 10;
  in.origin_y_mm = int64_t{std::lround(a.pose.position.y * 100.0f)} * 10;
  in.resolution_mm = resolution_mm;
  in.stride = stride;
  in.n_points = n_points;
  in.n_modes = n_modes;
  for (int m = 0; m < n_modes; ++m) {
    in.modes[static_cast<size_t>(m)] = {
        m, static_cast<uint8_t>(40 * m),
        &a.modes[static_cast<size_t>(m)].points[static_cast<size_t>(stride - 1)], stride};
  }
  return in;
}

// The planner sizes L1 from L0's pass: each prefix size must be exactly the
// size of the stream of that many modes, encoded on its own.
TEST(CurveCoding, PrefixSizesAreTheSizesOfTheShorterStreams) {
  std::array<uint8_t, curve::kMaxBytes> buffer{};
  int compared = 0;
  for (const Shape shape : {Shape::kRandomWalk, Shape::kZigZag, Shape::kJumps, Shape::kSmooth}) {
    for (const AgentPrediction& a : agents_shaped(shape, 6, 21)) {
      for (const int res_mm : {10, 100, 1000}) {
        for (const int stride : {1, 2}) {
          const curve::AgentInput full = agent_input(a, kModes, stride, kSteps / stride, res_mm);
          std::array<size_t, kMaxModes + 1> prefix{};
          const size_t all = curve::encode_agent(full, buffer, nullptr, &prefix);
          EXPECT_EQ(prefix[kModes], all);
          for (int m = 1; m <= kModes; ++m) {
            const size_t alone =
                curve::encode_agent(agent_input(a, m, stride, kSteps / stride, res_mm), buffer);
            EXPECT_EQ(prefix[static_cast<size_t>(m)], alone) << m << " modes at " << res_mm;
            ++compared;
          }
        }
      }
    }
  }
  // A mode that cannot be coded (a point 10,000 km away: beyond kMaxResidual
  // at 1 mm) ends the prefixes that can.
  auto far = agents_shaped(Shape::kSmooth, 1, 4)[0];
  far.modes[3].points[17].x = 1e7f;
  std::array<size_t, kMaxModes + 1> prefix{};
  EXPECT_EQ(curve::encode_agent(agent_input(far, kModes, 1, kSteps, 1), buffer, nullptr, &prefix),
            0u);
  for (int m = 1; m <= kModes; ++m) {
    const size_t alone = curve::encode_agent(agent_input(far, m, 1, kSteps, 1), buffer);
    EXPECT_EQ(prefix[static_cast<size_t>(m)], alone) << m << " modes";
    EXPECT_EQ(alone == 0, m > 3) << m << " modes";
  }
  EXPECT_EQ(compared, 4 * 6 * 3 * 2 * kModes);
}

// The planner skips a level min_stream_bytes rules out: it must never be
// above a real stream, and is close to a standing agent's.
TEST(CurveCoding, MinStreamBytesIsALowerBound) {
  std::array<uint8_t, curve::kMaxBytes> buffer{};
  AgentPrediction still;
  still.pose.position = {12.34f, -5.6f};
  for (ModePrediction& m : still.modes) m.points.fill(still.pose.position);
  for (int m = 1; m <= kMaxModes; ++m) {
    for (const int n : {1, 10, 25, 50, 80}) {
      const size_t size = curve::encode_agent(agent_input(still, m, 1, n, 1000), buffer);
      EXPECT_GE(size, curve::min_stream_bytes(m)) << m << " modes, " << n << " points";
      if (n == 1) {
        EXPECT_LE(size, curve::min_stream_bytes(m) + 2) << m << " modes";
      }
    }
  }
  for (const Shape shape : {Shape::kRandomWalk, Shape::kZigZag, Shape::kSmooth}) {
    for (const AgentPrediction& a : agents_shaped(shape, 4, 8)) {
      for (int m = 1; m <= kModes; ++m) {
        EXPECT_GE(curve::encode_agent(agent_input(a, m, 5, 10, 1000), buffer),
                  curve::min_stream_bytes(m));
      }
    }
  }
}

// The fit computes the integer curve in doubles (scale_round_exact): the same
// integers as the receiver's scale_round, over the whole range the coding
// allows (|control| <= 2^31, n <= 80, degree <= 3, resolution < 2^16).
TEST(CurveCoding, ScaleRoundExactIsScaleRound) {
  std::mt19937_64 rng(5);
  int checked = 0;
  for (const int64_t res : {1, 10, 100, 140, 1000, 65535}) {
    for (int n = 1; n <= kMaxFutureSteps; n += 7) {
      for (int d = 1; d <= curve::kMaxDegree; ++d) {
        int64_t den = 1;
        for (int i = 0; i < d; ++i) den *= n;
        const double inv = 1.0 / static_cast<double>(den);
        const auto check = [&](int64_t num) {
          ASSERT_EQ(curve::scale_round_exact(static_cast<double>(num), static_cast<double>(den),
                                             inv, static_cast<double>(res)),
                    static_cast<double>(curve::scale_round(num, den, res)))
              << num << " / " << den << " * " << res;
          ++checked;
        };
        // Around multiples and half multiples of den, small and at the limits.
        for (const int64_t q : {int64_t{0}, int64_t{1}, int64_t{-1}, int64_t{12345},
                                int64_t{-98765}, curve::kMaxControl - 1, -curve::kMaxControl}) {
          for (int64_t e = -2; e <= 2; ++e) {
            check(q * den + e);
            check(q * den + den / 2 + e);
          }
        }
        for (int i = 0; i < 200; ++i) {
          check(static_cast<int64_t>(rng() % (uint64_t{1} << 32)) * den / 2 -
                (int64_t{1} << 31) * den / 2 + static_cast<int64_t>(rng() % 7));
        }
      }
    }
  }
  EXPECT_GT(checked, 10000);
}

// The fit's point-major pseudo-inverse and double weights are copies.
TEST(CurveCoding, BasisCopiesArePinvAndWeights) {
  for (const int n : {1, 2, 3, 10, 25, 50, 80}) {
    curve::Basis b;
    curve::make_basis(n, &b);
    for (int j = 0; j < n; ++j) {
      const auto& row = b.pinv_by_point[static_cast<size_t>(j)];
      size_t k = 0;
      for (size_t d = 1; d <= curve::kMaxDegree; ++d) {
        for (size_t i = 0; i < d; ++i, ++k) {
          EXPECT_EQ(row[k], b.ok[d] ? b.pinv[d][i][static_cast<size_t>(j)] : 0.0);
          EXPECT_EQ(b.weight_d[d][i][static_cast<size_t>(j)],
                    static_cast<double>(b.weight[d][static_cast<size_t>(j)][i]));
        }
      }
      EXPECT_EQ(row[6], 0.0);
      EXPECT_EQ(row[7], 0.0);
    }
  }
}

}  // namespace
}  // namespace i2x::payload
