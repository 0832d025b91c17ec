// The vehicle side of the V2X payload: verifies every fragment before reading
// it, reassembles a cycle from fragments in any order, drops stale and
// duplicate fragments, and hands out the joint scenes. Every rejected fragment
// is counted by cause; a bad fragment never costs a good one.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>

#include "i2x/io/signal_snapshot.h"
#include "i2x/payload/prediction_encoder.h"

namespace i2x::payload {

enum class FragmentStatus : uint8_t {
  kAccepted = 0,
  kTooShort,        // fewer bytes than any FlatBuffer
  kOversized,       // larger than ReceiverConfig::max_fragment_bytes
  kBadIdentifier,   // not an "I2XP" buffer
  kVerifyFailed,    // FlatBuffers Verifier rejected it
  kOutOfRange,      // a field outside its documented range
  kTooManyAgents,   // more agents than the receiver keeps
  kDuplicateAgent,  // a track id twice in one cycle
  kInconsistent,    // disagrees with earlier fragments of its cycle
  kStale,           // its cycle is already delivered, expired or too old
  kDuplicate,       // this fragment of this cycle was already received
  kTooManySources,  // more RSUs than the receiver tracks at once
};
inline constexpr int kFragmentStatusCount = 12;
const char* fragment_status_name(FragmentStatus status);

struct ReceivedMode {
  int scene = 0;  // index into ReceivedCycle::scene_probabilities
  float probability = 0.0f;
  int stride = 1;  // point j is at time (j + 1) * stride * dt_s
  int num_points = 0;
  std::array<Point, kMaxFutureSteps> points{};
  // PathCoding::kCurve: the curve the points' residuals were added to (degree
  // 0..3; control points per axis in units of the cycle's resolution from the
  // agent's wire position, [0] = 0). -1: the mode came as Modes deltas.
  int curve_degree = -1;
  std::array<std::array<int64_t, 4>, 2> curve_control{};
};

struct ReceivedAgent {
  uint32_t track_id = 0;
  AgentType type = AgentType::kUnknown;
  Pose pose;
  int fragment_index = 0;
  int num_modes = 0;
  std::array<ReceivedMode, kMaxModes> modes{};
};

struct ReceivedCycle {
  uint32_t rsu_id = 0;
  uint32_t cycle = 0;
  uint64_t time_ms = 0;
  float dt_s = 0.0f;
  int horizon_steps = 0;
  float resolution_m = 0.0f;
  int num_scenes = 0;
  std::array<float, kMaxModes> scene_probabilities{};
  io::SignalSnapshot signal;  // time_ns = time_ms in nanoseconds
  int fragment_count = 0;
  uint64_t fragments_received = 0;  // bit i: fragment i arrived
  bool complete = false;            // false: delivered on timeout or eviction
  std::span<const ReceivedAgent> agents;
};

// Joint scene k is every agent's mode with scene == k. Returns the agent's
// future in `scene`, or nullptr when the RSU thinned that mode away.
const ReceivedMode* mode_in_scene(const ReceivedAgent& agent, int scene);

struct ReceiverConfig {
  int max_agents = 256;  // per cycle
  int max_modes = kMaxModes;
  int max_steps = kMaxFutureSteps;
  size_t max_fragment_bytes = kMaxMtu;
  int64_t assembly_timeout_ns = 300'000'000;  // then a partial cycle is delivered
  int cycles_in_flight = 3;                   // <= kMaxCyclesInFlight
  int64_t source_forget_ns = 5'000'000'000;   // a silent RSU's entry may go to a new one
  // How far an RSU's next complete cycle may run ahead of its newest, beyond
  // the time that passed here, and still be "the next one" (see below).
  int64_t jump_slack_ms = 2'000;
};

// Which cycles are stale. Each RSU has a newest cycle (counter and time_ms):
// a fragment of a cycle not being assembled is stale when that cycle was
// delivered already, or when it is behind the newest (by fewer than
// kStaleWindowCycles) in both counter and time. Only a complete cycle moves
// the newest, and only when it follows it plausibly: counter and time ahead by
// no more than the time that passed here plus jump_slack_ms. A complete cycle
// that jumps (a forged or corrupt fragment, an RSU restart, a clock step) is
// delivered but held as a candidate; a second complete cycle that follows the
// candidate makes it the newest. So one unverified fragment never makes the
// real stream stale, cycles still assembling stay open, and a real jump costs
// one cycle's staleness check.
struct ReceiverCounters {
  std::array<uint64_t, kFragmentStatusCount> fragments{};  // by FragmentStatus
  uint64_t cycles_complete = 0;
  uint64_t cycles_incomplete = 0;
  uint64_t cycles_out_of_sequence = 0;  // complete, but did not follow the newest
  uint64_t newest_reanchored = 0;       // a jump confirmed by the cycle after it
  uint64_t of(FragmentStatus s) const { return fragments[static_cast<size_t>(s)]; }
};

// Verification alone (size, identifier, Verifier, ranges) of one fragment.
FragmentStatus verify_fragment(std::span<const uint8_t> bytes, const ReceiverConfig& config);

class PredictionReceiver {
 public:
  static constexpr int kMaxCyclesInFlight = 8;
  static constexpr int kMaxSources = 8;
  static constexpr int kStaleWindowCycles = 600;  // a minute at 10 Hz
  static constexpr int kRecentDelivered = 16;     // per RSU: late copies are stale
  using CycleHandler = std::function<void(const ReceivedCycle&)>;

  // Allocates all cycle storage here; accept() and expire() allocate nothing.
  // `on_cycle` runs inside accept()/expire(); the cycle is valid during the call.
  PredictionReceiver(const ReceiverConfig& config, CycleHandler on_cycle);
  ~PredictionReceiver();
  PredictionReceiver(const PredictionReceiver&) = delete;
  PredictionReceiver& operator=(const PredictionReceiver&) = delete;

  FragmentStatus accept(std::span<const uint8_t> bytes, int64_t now_ns);
  // Delivers cycles older than the assembly timeout as incomplete.
  void expire(int64_t now_ns);
  const ReceiverCounters& counters() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace i2x::payload
