#include "i2x/runtime/rsu_cycle.h"

#include <algorithm>
#include <cmath>

namespace i2x::runtime {
namespace {

payload::EncoderConfig encoder_for(payload::EncoderConfig config, const Predictor& predictor) {
  config.num_modes = predictor.num_modes();
  config.future_steps = predictor.future_steps();
  return config;
}

// The largest header (every signal group in use, times known) and one agent
// whose path zigzags, so neither delta coding can shorten it.
bool one_worst_agent_fits(const payload::EncoderConfig& config) {
  payload::PredictionEncoder encoder(config);
  if (!encoder.ok()) return false;
  io::SignalSnapshot signals;
  signals.controller_stale = false;
  signals.age_ns = 0;
  for (int g = 0; g < io::kMaxSignalGroups; ++g) {
    io::SignalGroupState& s = signals.groups[static_cast<size_t>(g)];
    s.group_id = static_cast<uint8_t>(g + 1);
    s.color = io::SignalColor::kGreen;
    s.event_state = io::EventState::kProtectedMovementAllowed;
    s.likely_end_s = s.min_end_s = s.max_end_s = 6000.0f;
  }
  payload::AgentPrediction agent;
  agent.track_id = 0xFFFFFFFFu;
  agent.type = payload::AgentType::kPedestrian;
  agent.pose = {{-20000.0f, 20000.0f}, 3.0f, 60.0f};
  for (int m = 0; m < config.num_modes && m < payload::kMaxModes; ++m) {
    agent.modes[static_cast<size_t>(m)].probability = 1.0f / static_cast<float>(config.num_modes);
    for (int t = 0; t < payload::kMaxFutureSteps; ++t) {
      const float zig = (t / 5 + t) % 2 ? 6.0f : -6.0f;
      agent.modes[static_cast<size_t>(m)].points[static_cast<size_t>(t)] = {
          agent.pose.position.x + zig, agent.pose.position.y - zig};
    }
  }
  payload::PredictionFrame frame;
  frame.cycle = 0xFFFFFFFFu;
  frame.time_ms = 4'000'000'000'000ull;
  for (int m = 0; m < config.num_modes && m < payload::kMaxModes; ++m) {
    frame.scene_probabilities[static_cast<size_t>(m)] = 1.0f / static_cast<float>(config.num_modes);
  }
  frame.signal = &signals;
  frame.agents = std::span<const payload::AgentPrediction>(&agent, 1);
  payload::EncodeStats stats;
  return encoder.encode(frame, &stats) == payload::EncodeError::kOk &&
         encoder.fragment_count() >= 1 && stats.agents_sent == 1;
}

}  // namespace

bool check_payload_config(const payload::EncoderConfig& config, std::string* error) {
  if (config.mtu > payload::kMaxMtu) {
    *error = "MTU " + std::to_string(config.mtu) + " is more than the encoder's " +
             std::to_string(payload::kMaxMtu) + " bytes (one UDP datagram)";
    return false;
  }
  if (one_worst_agent_fits(config)) return true;
  // The smallest MTU that fits, for the message (fitting is monotone in the MTU).
  payload::EncoderConfig c = config;
  size_t lo = config.mtu, hi = payload::kMaxMtu;
  c.mtu = hi;
  c.cycle_byte_budget = std::max(c.cycle_byte_budget, hi);
  if (!one_worst_agent_fits(c)) {
    *error = "the payload settings leave no room for an agent at any MTU";
    return false;
  }
  while (hi - lo > 1) {
    c.mtu = lo + (hi - lo) / 2;
    (one_worst_agent_fits(c) ? hi : lo) = c.mtu;
  }
  *error = "MTU " + std::to_string(config.mtu) + " (budget " +
           std::to_string(config.cycle_byte_budget) +
           " B a cycle) cannot carry the header with every signal group and one agent at the "
           "coarsest detail: it needs at least " +
           std::to_string(hi) + " bytes";
  return false;
}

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

RsuCycle::RsuCycle(const RsuCycleConfig& config, Predictor* model, PayloadSink* sink,
                   CycleClock* clock)
    : config_(config),
      tracks_(config.tracks),
      model_(model),
      fallback_(config.tracks.history_steps, config.future_steps, config.dt_s),
      sink_(sink),
      clock_(clock ? clock : steady_clock()),
      model_encoder_(encoder_for(config.encoder, model ? *model : fallback_)),
      fallback_encoder_(encoder_for(config.encoder, fallback_)),
      deadline_(config.deadline_ns, model ? static_cast<int>(model->sizes().size()) : 1),
      latency_(static_cast<size_t>(CycleStage::kCount)),
      slots_(static_cast<size_t>(tracks_.capacity())),
      agents_(static_cast<size_t>(tracks_.capacity())) {}

CycleResult RsuCycle::run(const tracks::TrackFrame& frame, const io::SignalSnapshot& signals,
                          uint64_t time_ms) {
  CycleResult result;
  const int64_t t_start = clock_->now_ns();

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
  const int64_t t_ingested = clock_->now_ns();

  std::array<float, payload::kMaxModes> scene_probabilities{};
  const std::span<payload::AgentPrediction> out(agents_.data(), n);
  const PredictionRequest request{&tracks_, std::span<const int>(slots_.data(), n), &signals};
  Predictor* used = predict(request, out, scene_probabilities, t_ingested - t_start, &result);
  if (used == &fallback_) fallback_.predict(request, out, scene_probabilities);
  result.used_model = used != &fallback_;
  counters_.model_cycles += result.used_model ? 1 : 0;
  last_predictor_ = used->name();
  last_scene_probabilities_ = scene_probabilities;
  result.modes = used->num_modes();
  result.future_steps = used->future_steps();
  const int64_t t_predicted = clock_->now_ns();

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
  const int64_t t_encoded = clock_->now_ns();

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
  const int64_t t_end = clock_->now_ns();

  result.stage_ns = {t_ingested - t_start, t_predicted - t_ingested, t_encoded - t_predicted,
                     t_end - t_encoded, t_end - t_start};
  for (size_t s = 0; s < result.stage_ns.size(); ++s) latency_[s].record(result.stage_ns[s]);
  deadline_.record_cycle(t_end - t_start);
  ++counters_.cycles;
  result.agents = static_cast<int>(n);
  return result;
}

// The model when the deadline monitor lets it run (held to the size it
// plans), else the fallback, which the caller runs.
Predictor* RsuCycle::predict(const PredictionRequest& request,
                             std::span<payload::AgentPrediction> out,
                             std::span<float> scene_probabilities, int64_t elapsed_ns,
                             CycleResult* result) {
  if (!model_) {
    ++counters_.fallback_no_model;
    return &fallback_;
  }
  const ModelPlan plan = deadline_.plan(elapsed_ns);
  if (!plan.run) {
    ++counters_.fallback_deadline;
    deadline_.record_skip();
    return &fallback_;
  }
  if (plan.size_cap != size_cap_) {
    model_->hold_to_size(plan.size_cap);
    size_cap_ = plan.size_cap;
  }
  ModelRun run;
  const int64_t t_model = clock_->now_ns();
  run.predicted = model_->predict(request, out, scene_probabilities);
  run.model_ns = clock_->now_ns() - t_model;
  run.elapsed_ns = elapsed_ns;
  run.size_ran = model_->last_size();
  // The hold left agents out when the model ran at the cap and more were asked
  // for than it holds (a run below the cap had room to spare).
  const std::span<const int> sizes = model_->sizes();
  run.hold_binds =
      plan.size_cap >= 0 && static_cast<size_t>(plan.size_cap) < sizes.size() &&
      run.size_ran >= plan.size_cap &&
      static_cast<size_t>(sizes[static_cast<size_t>(plan.size_cap)]) < request.slots.size();
  deadline_.record_model_run(plan, run);
  result->deadline_event = deadline_.last_event();
  if (run.predicted) return model_;
  ++counters_.fallback_failed;
  std::fill(scene_probabilities.begin(), scene_probabilities.end(), 0.0f);
  return &fallback_;
}

}  // namespace i2x::runtime
