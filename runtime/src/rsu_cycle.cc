#include "i2x/runtime/rsu_cycle.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace i2x::runtime {
namespace {

int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

payload::EncoderConfig encoder_for(payload::EncoderConfig config, const Predictor& predictor) {
  config.num_modes = predictor.num_modes();
  config.future_steps = predictor.future_steps();
  return config;
}

}  // namespace

const char* to_string(CycleStage stage) {
  switch (stage) {
    case CycleStage::kIngest:
      return "ingest";
    case CycleStage::kPredict:
      return "predict";
    case CycleStage::kEncode:
      return "encode";
    case CycleStage::kSend:
      return "send";
    case CycleStage::kTotal:
      return "total";
    default:
      return "?";
  }
}

RsuCycle::RsuCycle(const RsuCycleConfig& config, Predictor* model, PayloadSink* sink)
    : config_(config),
      tracks_(config.tracks),
      model_(model),
      fallback_(config.tracks.history_steps, config.future_steps, config.dt_s),
      sink_(sink),
      model_encoder_(encoder_for(config.encoder, model ? *model : fallback_)),
      fallback_encoder_(encoder_for(config.encoder, fallback_)),
      deadline_(config.deadline_ns),
      latency_(static_cast<size_t>(CycleStage::kCount)),
      slots_(static_cast<size_t>(tracks_.capacity())),
      agents_(static_cast<size_t>(tracks_.capacity())) {}

CycleResult RsuCycle::run(const tracks::TrackFrame& frame, const io::SignalSnapshot& signals,
                          uint64_t time_ms) {
  CycleResult result;
  const int64_t t_start = now_ns();

  tracks_.begin_step();
  const int n_tracks = std::clamp(frame.num_tracks, 0, tracks::kMaxTracksPerFrame);
  for (int i = 0; i < n_tracks; ++i) tracks_.observe(frame.tracks[static_cast<size_t>(i)]);
  tracks_.end_step();

  size_t n = 0;
  const size_t max_agents = std::min<size_t>(
      agents_.size(), static_cast<size_t>(std::max(config_.encoder.max_agents, 0)));
  for (const int slot : tracks_.live_slots()) {
    if (n == max_agents) break;
    const TrackStep* newest = tracks_.newest(slot);
    if (!newest) continue;
    slots_[n] = slot;
    payload::AgentPrediction& a = agents_[n];
    a.track_id = tracks_.track_id(slot);
    a.type = tracks_.type(slot);
    // The pose is the agent's at the cycle time: an agent not observed in this
    // cycle is moved on from its last observation at its last velocity, so
    // receivers never mistake an old position for the present one.
    const float since_s = config_.dt_s * static_cast<float>(tracks_.missing_steps(slot));
    a.pose.position = {newest->motion.position.x + newest->motion.velocity.x * since_s,
                       newest->motion.position.y + newest->motion.velocity.y * since_s};
    a.pose.heading_rad = newest->heading;
    a.pose.speed_m_s = std::hypot(newest->motion.velocity.x, newest->motion.velocity.y);
    ++n;
  }
  last_agent_count_ = n;
  const int64_t t_ingested = now_ns();

  std::array<float, payload::kMaxModes> scene_probabilities{};
  const std::span<payload::AgentPrediction> out(agents_.data(), n);
  const PredictionRequest request{&tracks_, std::span<const int>(slots_.data(), n), &signals};
  Predictor* used = &fallback_;
  if (!model_) {
    ++counters_.fallback_no_model;
  } else if (!deadline_.model_fits(t_ingested - t_start)) {
    ++counters_.fallback_deadline;
    deadline_.record_fallback();
  } else {
    const int64_t t_model = now_ns();
    const bool ok = model_->predict(request, out, scene_probabilities);
    deadline_.record_model_run(now_ns() - t_model);
    if (ok) {
      used = model_;
    } else {
      ++counters_.fallback_failed;
      scene_probabilities = {};
    }
  }
  if (used == &fallback_) fallback_.predict(request, out, scene_probabilities);
  result.used_model = used != &fallback_;
  counters_.model_cycles += result.used_model ? 1 : 0;
  last_predictor_ = used->name();
  last_scene_probabilities_ = scene_probabilities;
  result.modes = used->num_modes();
  result.future_steps = used->future_steps();
  const int64_t t_predicted = now_ns();

  payload::PredictionFrame prediction;
  prediction.rsu_id = config_.encoder.rsu_id;
  prediction.cycle = cycle_++;
  prediction.time_ms = time_ms;
  result.cycle = prediction.cycle;
  result.time_ms = time_ms;
  prediction.scene_probabilities = scene_probabilities;
  prediction.signal = &signals;
  prediction.agents = out;
  payload::PredictionEncoder& encoder = result.used_model ? model_encoder_ : fallback_encoder_;
  payload::EncodeStats stats;
  result.encode_error = encoder.encode(prediction, &stats);
  const int64_t t_encoded = now_ns();

  if (result.encode_error != payload::EncodeError::kOk) {
    ++counters_.encode_errors;
  } else {
    for (int f = 0; f < encoder.fragment_count(); ++f) {
      const std::span<const uint8_t> bytes = encoder.fragment(f);
      if (sink_ && !sink_->send(bytes)) ++counters_.send_failed;
      counters_.max_fragment_bytes = std::max<uint64_t>(counters_.max_fragment_bytes, bytes.size());
    }
    result.fragments = stats.fragments;
    result.bytes = stats.bytes;
    counters_.fragments += static_cast<uint64_t>(stats.fragments);
    counters_.payload_bytes += stats.bytes;
    counters_.agents_predicted += static_cast<uint64_t>(stats.agents_sent);
    counters_.agents_dropped_budget += static_cast<uint64_t>(stats.agents_dropped);
    counters_.agents_invalid += static_cast<uint64_t>(stats.agents_invalid);
  }
  const int64_t t_end = now_ns();

  result.stage_ns = {t_ingested - t_start, t_predicted - t_ingested, t_encoded - t_predicted,
                     t_end - t_encoded, t_end - t_start};
  for (size_t s = 0; s < result.stage_ns.size(); ++s) latency_[s].record(result.stage_ns[s]);
  deadline_.record_cycle(t_end - t_start);
  ++counters_.cycles;
  result.agents = static_cast<int>(n);
  return result;
}

}  // namespace i2x::runtime
