// The RSU side of the V2X payload: one cycle's joint prediction in, MTU-sized
// self-contained FlatBuffers fragments (io/payload/prediction.fbs) out, within
// a per-cycle byte budget. See io/payload/README.md for the priority order.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string_view>

#include "i2x/io/signal_snapshot.h"

namespace i2x::payload {

// Compile-time maxima; the configured K, T_f and dt are runtime values below.
inline constexpr int kMaxModes = 8;
inline constexpr int kMaxFutureSteps = 80;
inline constexpr int kMaxFragments = 64;
inline constexpr size_t kMaxMtu = 65000;  // a UDP datagram

// Numbering of prediction.fbs AgentType (scene.py AGENT_* + 1).
enum class AgentType : uint8_t {
  kUnknown = 0,
  kCar = 1,
  kBus = 2,
  kTruck = 3,
  kMotorcycle = 4,
  kBicycle = 5,
  kPedestrian = 6,
};

struct Point {
  float x = 0.0f;  // metres, map frame
  float y = 0.0f;
};

struct Pose {
  Point position;
  float heading_rad = 0.0f;
  float speed_m_s = 0.0f;
};

struct ModePrediction {
  float probability = 0.0f;                     // this agent's probability of the mode
  std::array<Point, kMaxFutureSteps> points{};  // absolute positions at (t + 1) * dt
};

// Mode k of every agent belongs to joint scene k.
struct AgentPrediction {
  uint32_t track_id = 0;
  AgentType type = AgentType::kUnknown;
  Pose pose;
  std::array<ModePrediction, kMaxModes> modes{};
};

struct PredictionFrame {
  uint32_t rsu_id = 0;
  uint32_t cycle = 0;
  uint64_t time_ms = 0;
  std::array<float, kMaxModes> scene_probabilities{};
  const io::SignalSnapshot* signal = nullptr;  // may be null: sent as stale, no groups
  std::span<const AgentPrediction> agents;
};

struct ConflictZone {
  Point centre;
  float radius_m = 0.0f;
};

// How agents' modes go on the wire (prediction.fbs PathCoding), see
// io/payload/README.md for bytes and error of each.
enum class PathCoding : uint8_t {
  kModes = 0,  // a Mode table per mode, 1-2 bytes a point
  kCurve = 1,  // one bit stream per agent: Bezier curve + Rice-coded residuals
};
// "modes" / "curve" <-> PathCoding; false for any other name.
bool parse_path_coding(std::string_view name, PathCoding* out);
const char* path_coding_name(PathCoding coding);

struct EncoderConfig {
  uint32_t rsu_id = 0;
  int num_modes = 6;          // K, <= kMaxModes
  int future_steps = 50;      // T_f, <= kMaxFutureSteps
  float dt_s = 0.1f;          // time between future points
  float resolution_m = 0.1f;  // size of one unit: max error half of it per axis
  PathCoding coding = PathCoding::kCurve;
  size_t mtu = 1200;                     // bytes per fragment, <= kMaxMtu
  size_t cycle_byte_budget = 16 * 1200;  // all fragments of one cycle together
  int max_agents = 256;                  // agents one frame may carry
  // Agents nearest any zone (distance to its edge) are sent first and in most
  // detail. Empty: distance to the map origin.
  std::array<ConflictZone, 8> conflict_zones{};
  int num_conflict_zones = 0;
};

// How much of an agent's prediction a fragment carries, richest first.
struct DetailLevel {
  int max_modes;  // the most probable modes
  int stride;     // every stride-th point
};
// The order of io/payload/README.md: all modes, 3 modes, 3 thinned, 1 thinned.
inline constexpr std::array<DetailLevel, 4> kDetailLevels{{{kMaxModes, 1}, {3, 1}, {3, 2}, {1, 5}}};

struct EncodeStats {
  int fragments = 0;
  size_t bytes = 0;  // all fragments together
  int agents_sent = 0;
  int agents_dropped = 0;  // over the budget (lowest priority)
  int agents_invalid = 0;  // non-finite pose or points: never sent
  std::array<int, kDetailLevels.size()>
      agents_at_level{};  // how many agents went at each DetailLevel
};

// kFragmentOverflow means a size bound in the planner is wrong: a bug, never input.
enum class EncodeError : uint8_t { kOk, kBadConfig, kTooManyAgents, kFragmentOverflow };

// Allocates its buffers once in the constructor; encode() allocates nothing.
class PredictionEncoder {
 public:
  explicit PredictionEncoder(const EncoderConfig& config);
  ~PredictionEncoder();
  PredictionEncoder(const PredictionEncoder&) = delete;
  PredictionEncoder& operator=(const PredictionEncoder&) = delete;

  // False when the configuration is outside the compile-time maxima.
  bool ok() const;

  // Encodes one cycle; the fragments stay valid until the next encode().
  EncodeError encode(const PredictionFrame& frame, EncodeStats* stats);
  int fragment_count() const;
  std::span<const uint8_t> fragment(int index) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace i2x::payload
