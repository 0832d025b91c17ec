// The RSU's 10 Hz cycle: ingest one perception frame and the signal snapshot
// into the track table, predict (the model, or the constant-velocity fallback
// when the model would miss the deadline or fails), encode the joint scenes
// into MTU-sized fragments and hand them to the sink. Everything is sized at
// construction; run() allocates nothing and never blocks.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "i2x/io/signal_snapshot.h"
#include "i2x/payload/prediction_encoder.h"
#include "i2x/runtime/cycle_clock.h"
#include "i2x/runtime/deadline_monitor.h"
#include "i2x/runtime/latency_recorder.h"
#include "i2x/runtime/predictor.h"
#include "i2x/runtime/track_table.h"
#include "i2x/tracks/track_frame.h"

namespace i2x::runtime {

// Where a cycle's fragments go (UDP, a capture file, a test's vector).
class PayloadSink {
 public:
  virtual ~PayloadSink() = default;
  // Returns false when the fragment could not be sent; the cycle counts it.
  virtual bool send(std::span<const uint8_t> fragment) = 0;
};

struct RsuCycleConfig {
  TrackTableConfig tracks;
  payload::EncoderConfig encoder;  // num_modes/future_steps come from the predictors
  int64_t deadline_ns = 100'000'000;
  float dt_s = 0.1f;
  int future_steps = 50;
};

enum class CycleStage { kIngest, kPredict, kEncode, kSend, kTotal, kCount };
const char* to_string(CycleStage stage);

struct CycleCounters {
  uint64_t cycles = 0;
  uint64_t model_cycles = 0;
  uint64_t fallback_deadline = 0;  // the model would have overrun, or is too slow now
  uint64_t fallback_failed = 0;    // the model declined this cycle
  uint64_t fallback_no_model = 0;  // no model configured
  uint64_t encode_errors = 0;
  uint64_t fragments = 0;
  uint64_t payload_bytes = 0;
  uint64_t max_fragment_bytes = 0;
  uint64_t send_failed = 0;
  uint64_t agents_predicted = 0;
  uint64_t agents_dropped_budget = 0;
  uint64_t agents_invalid = 0;
};

// What one cycle did, for progress lines and tests.
struct CycleResult {
  bool used_model = false;
  DeadlineEvent deadline_event = DeadlineEvent::kNone;  // what this cycle's model run changed
  int agents = 0;
  int fragments = 0;
  size_t bytes = 0;
  payload::EncodeError encode_error = payload::EncodeError::kOk;
  uint32_t cycle = 0;    // the payload's cycle number
  uint64_t time_ms = 0;  // and its time
  int modes = 0;         // K of the predictor that ran
  int future_steps = 0;  // its T_f
  std::array<int64_t, static_cast<size_t>(CycleStage::kCount)> stage_ns{};  // this cycle's
};

// Start-up check of the payload settings against what the encoder can fill:
// every fragment repeats the cycle header with the signal state, so the MTU
// must hold that header with every signal group in use plus one agent at the
// coarsest detail, or cycles would go out with no agent or no fragment at all
// (io/payload/README.md promises that the first fragment always goes out).
// False with the smallest MTU that would do in `error`. Allocates.
bool check_payload_config(const payload::EncoderConfig& config, std::string* error);

class RsuCycle {
 public:
  // `model` may be null (fallback only). The predictors must outlive the cycle,
  // and so must `clock` (null: the steady clock; tests inject a ManualClock).
  RsuCycle(const RsuCycleConfig& config, Predictor* model, PayloadSink* sink,
           CycleClock* clock = nullptr);

  CycleResult run(const tracks::TrackFrame& frame, const io::SignalSnapshot& signals,
                  uint64_t time_ms);

  const TrackTable& tracks() const { return tracks_; }
  const CycleCounters& counters() const { return counters_; }
  const DeadlineMonitor& deadline() const { return deadline_; }
  LatencySummary latency(CycleStage stage) const {
    return latency_[static_cast<size_t>(stage)].summary();
  }
  // The predictions of the last cycle, in the order they were encoded.
  std::span<const payload::AgentPrediction> last_predictions() const {
    return {agents_.data(), last_agent_count_};
  }
  const char* last_predictor() const { return last_predictor_; }
  // The joint scenes' probabilities of the last cycle (K of them; zeros after a fallback).
  const std::array<float, payload::kMaxModes>& last_scene_probabilities() const {
    return last_scene_probabilities_;
  }

 private:
  Predictor* predict(const PredictionRequest& request, std::span<payload::AgentPrediction> out,
                     std::span<float> scene_probabilities, int64_t elapsed_ns, CycleResult* result);

  RsuCycleConfig config_;
  TrackTable tracks_;
  Predictor* model_;
  ConstantVelocityPredictor fallback_;
  PayloadSink* sink_;
  CycleClock* clock_;
  payload::PredictionEncoder model_encoder_;
  payload::PredictionEncoder fallback_encoder_;
  DeadlineMonitor deadline_;
  int size_cap_ = -1;  // the hold the model was last given
  std::vector<LatencyRecorder> latency_;
  std::vector<int> slots_;
  std::vector<payload::AgentPrediction> agents_;
  size_t last_agent_count_ = 0;
  const char* last_predictor_ = "";
  std::array<float, payload::kMaxModes> last_scene_probabilities_{};
  uint32_t cycle_ = 0;
  CycleCounters counters_;
};

}  // namespace i2x::runtime
