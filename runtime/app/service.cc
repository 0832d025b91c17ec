// i2x-rsu: what every mode shares (service.h).
#include "service.h"

#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <fstream>

#include "process_memory.h"

namespace fs = std::filesystem;

namespace i2x::rsu_app {

namespace {

volatile std::sig_atomic_t g_stop = 0;
void request_stop(int) { g_stop = 1; }

#ifdef I2X_HAVE_I2XTRAJ_RT
std::string join_sizes(std::span<const int> sizes) {
  std::string text;
  for (const int n : sizes) text += (text.empty() ? "" : "/") + std::to_string(n);
  return text;
}
#endif

}  // namespace

void install_stop_handlers() {
  std::signal(SIGINT, request_stop);
  std::signal(SIGTERM, request_stop);
}

bool stop_requested() { return g_stop != 0; }

void log_event(const char* what, const std::string& detail) {
  std::fprintf(stderr, "i2x-rsu: %s: %s\n", what, detail.c_str());
}

const char* numeric_name(runtime::NumericPath numeric) {
  return numeric == runtime::NumericPath::kFixed ? "fixed" : "float";
}

bool split_host_port(const std::string& text, std::string* host, uint16_t* port) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon + 1 == text.size()) return false;
  const std::string digits = text.substr(colon + 1);
  if (digits.find_first_not_of("0123456789") != std::string::npos || digits.size() > 5)
    return false;
  const int value = std::stoi(digits);
  if (value > 65535) return false;
  *host = text.substr(0, colon);
  *port = static_cast<uint16_t>(value);
  return true;
}

void add_common_options(CLI::App* app, CommonOptions* o) {
  app->add_option("--board", o->board, "Board profile name (boards/profiles/NAME.toml)");
  app->add_option("--profile", o->profile, "Board profile file (instead of --board)");
  app->add_option("--dbc", o->dbc, "DBC of the controller's CAN frames");
  app->add_option("--capture", o->capture, "Write every payload fragment to this capture file");
  app->add_option("--udp", o->udp, "Send every payload fragment to HOST:PORT");
  app->add_option("--radio", o->radio,
                  "Hand every fragment to a roadside radio at HOST[:PORT] (default port 1516) as "
                  "an RSU 4.1 immediate-forward message; PSID, channel, priority from the board "
                  "profile's [radio]");
  app->add_option("--stats-json", o->stats_json, "Write the run's statistics as JSON");
  app->add_option("--rsu-id", o->rsu_id, "RSU id in every payload");
  app->add_option("--payload-coding", o->payload_coding,
                  "Path coding of the payload: curve (compact) or modes (default: the board "
                  "profile's [v2x] coding)");
  app->add_option("--payload-resolution-mm", o->payload_resolution_mm,
                  "Payload unit in mm; max error half of it per axis (default: the profile's)")
      ->check(CLI::Range(1, 1000));
  app->add_flag("--quiet", o->quiet, "No progress line");
  app->add_option("--predictor", o->predictor,
                  "model (the generated I2XTraj-RT; default) or cv (constant velocity only)")
      ->check(CLI::IsMember({"model", "cv"}));
  app->add_option("--numeric", o->numeric,
                  "Numeric path of the model: float or fixed (the fixed-point model, issue 19); "
                  "default: the board profile's [model] numeric")
      ->check(CLI::IsMember({"float", "fixed"}));
  app->add_option("--deadline-ms", o->deadline_ms,
                  "Cycle deadline, overriding the board profile's (a slow or shared host; an "
                  "offline check of the model's numbers)")
      ->check(CLI::Range(1, 3'600'000));
  app->add_option("--model-card", o->model_card,
                  "Model card of the generated model (default models/i2xtraj-rt/model_card.json)");
  app->add_option("--map", o->map, "Intersection map JSON (replay: the recording's map.json)");
  app->add_option("--signal-heads", o->signal_heads,
                  "Traffic-light CSV naming each signal head's stop line and lane "
                  "(replay: the recording's traffic_lights.csv)");
  add_http_options(app, o);
}

bool FragmentSinks::send(std::span<const uint8_t> fragment) {
  bool ok = true;
  if (use_capture) ok = capture.write(fragment) && ok;
  if (use_udp) ok = udp.send(fragment) && ok;
  if (use_radio) ok = send_to_radio(fragment) && ok;
  return ok;
}

bool FragmentSinks::send_to_radio(std::span<const uint8_t> fragment) {
  const std::string_view message = radio_message.format(fragment);
  if (message.empty()) {
    ++radio_counters.refused;
    return false;
  }
  if (!radio.send({reinterpret_cast<const uint8_t*>(message.data()), message.size()})) {
    ++radio_counters.send_failed;
    return false;
  }
  ++radio_counters.sent;
  return true;
}

io::ImmediateForwardConfig radio_config(const runtime::RadioProfile& p) {
  io::ImmediateForwardConfig c;
  c.type = p.type;
  c.psid = static_cast<uint32_t>(p.psid);
  c.tx_channel = p.channel;
  c.priority = p.priority;
  c.tx_mode = p.tx_mode == "ALT" ? io::RadioTxMode::kAlternating : io::RadioTxMode::kContinuous;
  return c;
}

std::optional<io::SignalCanCodec> load_codec(const std::string& dbc_option, std::string* error) {
  const std::string path =
      dbc_option.empty() ? std::string(I2X_SOURCE_DIR) + "/io/signal_controller.dbc" : dbc_option;
  const io::DbcParseResult dbc = io::load_dbc(path);
  if (!dbc.dbc) {
    *error = path + ": " + dbc.error;
    return std::nullopt;
  }
  return io::SignalCanCodec::create(*dbc.dbc, error);
}

SignalCounts can_feed_signal_counts(const io::CanFeedCounters& c) {
  return {{"can_frames", "CAN frames", c.frames},
          {"group_updates", "group updates", c.group_updates},
          {"heartbeats", "heartbeats", c.heartbeats}};
}

// What both modes share: the board, the sinks, the cycle, the summary.

bool Service::setup(const CommonOptions& o) {
  std::string error;
  const std::string profile_path =
      o.profile.empty() ? std::string(I2X_SOURCE_DIR) + "/boards/profiles/" + o.board + ".toml"
                        : o.profile;
  std::vector<runtime::Slowdown> stalls;
  for (const std::string& text : o.inject_stalls) {
    runtime::Slowdown s;
    if (!runtime::parse_stall(text.c_str(), &s)) {
      return fail("--inject-stall " + text + ": want CYCLE:MS (MS at most 60000)");
    }
    stalls.push_back(s);
  }
  if (!runtime::load_board_profile(profile_path, &board, &error)) return fail(error);
  numeric = board.numeric;
  if (o.numeric == "float") {
    numeric = runtime::NumericPath::kFloat;
  } else if (o.numeric == "fixed") {
    numeric = runtime::NumericPath::kFixed;
  } else if (!o.numeric.empty()) {  // CLI11 checks it; a caller filling the options may not
    return fail("--numeric: '" + o.numeric + "' is neither float nor fixed");
  }
  if (!o.capture.empty()) {
    fs::create_directories(fs::absolute(o.capture).parent_path());
    if (!sinks_.capture.open(o.capture, &error)) return fail(error);
    sinks_.use_capture = true;
  }
  if (!o.udp.empty()) {
    std::string host;
    uint16_t port = 0;
    if (!split_host_port(o.udp, &host, &port)) return fail("--udp " + o.udp + ": want HOST:PORT");
    if (!sinks_.udp.open_sender(host, port, &error)) return fail("--udp " + o.udp + ": " + error);
    sinks_.use_udp = true;
  }
  if (!o.radio.empty() && !setup_radio(o.radio)) return false;
  // The model card is the one source of T_h, T_f and K, for the CV
  // predictor too, so switching predictors never changes the history.
  const std::string card_path =
      o.model_card.empty() ? std::string(I2X_SOURCE_DIR) + "/models/i2xtraj-rt/model_card.json"
                           : o.model_card;
  if (!runtime::load_model_card(card_path, &card, &error)) return fail(error);
  runtime::RsuCycleConfig config;
  config.tracks.capacity = board.n_max;
  config.tracks.history_steps = card.sizes.t_h;
  // A track with no observation left in the model's window goes.
  config.tracks.max_missing_steps = card.sizes.t_h - 1;
  config.future_steps = card.sizes.t_f;
  config.dt_s = static_cast<float>(card.constants.dt_s);
  config.encoder.rsu_id = o.rsu_id;
  config.encoder.mtu = static_cast<size_t>(board.mtu);
  const std::string coding = o.payload_coding.empty() ? board.payload_coding : o.payload_coding;
  if (!payload::parse_path_coding(coding, &config.encoder.coding)) {
    return fail("--payload-coding: '" + coding + "' is neither curve nor modes");
  }
  config.encoder.resolution_m =
      static_cast<float>(o.payload_resolution_mm > 0 ? o.payload_resolution_mm
                                                     : board.payload_resolution_mm) /
      1000.0f;
  config.encoder.max_agents = board.n_max;
  config.encoder.dt_s = config.dt_s;
  {
    payload::EncoderConfig payload_check = config.encoder;
    payload_check.num_modes = card.sizes.k;
    payload_check.future_steps = card.sizes.t_f;
    if (!runtime::check_payload_config(payload_check, &error)) {
      return fail(profile_path + ": v2x.mtu: " + error);
    }
  }
  if (o.deadline_ms > 0) board.deadline_ms = o.deadline_ms;
  config.deadline_ns = static_cast<int64_t>(board.deadline_ms) * 1'000'000;
  runtime::Predictor* predictor = nullptr;
  if (o.predictor == "model") {
    if (!setup_model(o, &config, &predictor)) return false;
  }
  if (!stalls.empty()) {
    if (!predictor) return fail("--inject-stall needs the model (--predictor model)");
    log_event("test", "injecting " + std::to_string(stalls.size()) + " model stall(s)");
    slowed_ = std::make_unique<runtime::SlowedPredictor>(predictor, runtime::steady_clock(),
                                                         std::move(stalls));
    predictor = slowed_.get();
  }
  cycle = std::make_unique<runtime::RsuCycle>(config, predictor, &sinks_);
  quiet_ = o.quiet;
  stats_json_ = o.stats_json;
  tty_ = isatty(STDERR_FILENO);
  return start_http(o);
}

// Constructs predictor P (and only P: the other numeric path's arena is never
// allocated) over the map and the head table, and makes it the active model.
template <class P>
bool Service::start_model(const runtime::SceneMap& map, runtime::ModelPredictorParts<P>* parts) {
  std::string error;
  if (!runtime::make_model_predictor(card, map, head_table, board.n_max, parts, &error)) {
    return fail(error);
  }
  model.predictor = parts->predictor.get();
  model.core = parts->predictor.get();
  model.heads = parts->heads.get();
  model.numeric = P::kFixedPoint ? runtime::NumericPath::kFixed : runtime::NumericPath::kFloat;
  model.scratch_bytes = parts->predictor->scratch().size();
  model.persistent_bytes = P::kPersistentBytes;
  return true;
}

bool Service::setup_model(const CommonOptions& o, runtime::RsuCycleConfig* config,
                          runtime::Predictor** predictor) {
#ifdef I2X_HAVE_I2XTRAJ_RT
  std::string error;
  runtime::SceneMap map;
  if (o.map.empty()) return fail("--predictor model needs --map (the intersection's map JSON)");
  if (!runtime::load_map_json(o.map, &map, &error)) return fail(error);
  config->tracks.center = {map.center[0], map.center[1]};
  if (o.signal_heads.empty()) {
    log_event("signal", "no --signal-heads: every light slot of the model stays masked");
  } else if (!runtime::load_signal_heads_csv(o.signal_heads, map, &head_table, &error)) {
    return fail(error);
  }
  int unmapped = 0;
  for (const runtime::SignalHead& h : head_table.heads) unmapped += h.signal_group == 0;
  if (unmapped > 0) {
    log_event("signal", std::to_string(unmapped) + " of " +
                            std::to_string(head_table.heads.size()) +
                            " signal heads have no signal group in the map: masked");
  }
  if (numeric == runtime::NumericPath::kFixed) {
#ifdef I2X_HAVE_I2XTRAJ_RT_FIXED
    if (!start_model(map, &fixed_model_)) return false;
#else
    return fail(board.name +
                ": numeric fixed, but this build has no fixed-point model (models/: no "
                "quant_params.json); use --numeric float");
#endif
  } else if (!start_model(map, &float_model_)) {
    return false;
  }
  const runtime::MapStats& ms = model.core->builder().map_stats();
  char arena[96];
  std::snprintf(arena, sizeof arena, "; arena %.2f MB (%.2f MB scratch + %.2f MB persistent)",
                static_cast<double>(model.scratch_bytes + model.persistent_bytes) * 1e-6,
                static_cast<double>(model.scratch_bytes) * 1e-6,
                static_cast<double>(model.persistent_bytes) * 1e-6);
  log_event("model",
            card.name + " (" + (numeric == runtime::NumericPath::kFixed ? "fixed point" : "float") +
                "): " + std::to_string(ms.segments) + " lane segments (" +
                std::to_string(ms.segments_cut) + " cut, " + std::to_string(ms.relations_missing) +
                " relations to missing lanes), " + std::to_string(ms.heads) + " signal heads (" +
                std::to_string(ms.heads_cut) + " cut), generated for N_max " +
                join_sizes(model.predictor->sizes()) + arena);
  *predictor = model.predictor;
  return true;
#else
  (void)o;
  (void)config;
  (void)predictor;
  return fail(
      "this build has no generated model (a cross build without I2X_HOST_CODEGEN); "
      "use --predictor cv");
#endif
}

bool Service::dump_inputs(const fs::path& dir, size_t cycle_index) {
#ifdef I2X_HAVE_I2XTRAJ_RT
  if (!model.core) return false;
  const runtime::SceneBuilder& builder = model.core->builder();
  const runtime::ModelPredictorCore& predictor = *model.core;
  const fs::path out = dir / ("cycle_" + std::to_string(cycle_index));
  fs::create_directories(out);
  // The exporter's golden layout: inputs.json / outputs.json manifests of raw files.
  nlohmann::json inputs = nlohmann::json::array(), outputs = nlohmann::json::array();
  const int rows = builder.rows();
  const int n_max = builder.card().sizes.n_max;  // the largest generated size
  const auto write = [&](nlohmann::json* manifest, const std::string& name, const std::string& file,
                         const void* data, size_t bytes, const char* dtype,
                         std::vector<int> shape) {
    std::ofstream(out / file, std::ios::binary)
        .write(static_cast<const char*>(data), static_cast<std::streamsize>(bytes));
    manifest->push_back({{"name", name}, {"dtype", dtype}, {"shape", shape}, {"file", file}});
  };
  for (const auto& t : builder.tensors()) {
    std::vector<int> shape = t.shape;
    size_t elements = t.elements;
    // Per-agent tensors keep the present rows only, as the golden files do.
    if (!shape.empty() && shape[0] == n_max && std::string(t.name) != "light_time" &&
        std::string(t.name) != "light_mask") {
      elements = elements / static_cast<size_t>(n_max) * static_cast<size_t>(rows);
      shape[0] = rows;
    }
    write(&inputs, t.name, std::string("in_") + t.name + ".bin", t.data,
          elements * (t.is_int64 ? 8 : 4), t.is_int64 ? "int64" : "float32", shape);
  }
  const int k = card.sizes.k, tf = card.sizes.t_f;
  write(&outputs, "traj_map", "out_traj_map.bin", predictor.traj_map().data(),
        static_cast<size_t>(rows) * static_cast<size_t>(k * tf * 2) * 4, "float32",
        {rows, k, tf, 2});
  write(&outputs, "agent_probs", "out_agent_probs.bin", predictor.agent_probs().data(),
        static_cast<size_t>(rows) * static_cast<size_t>(k) * 4, "float32", {rows, k});
  write(&outputs, "scene_probs", "out_scene_probs.bin", predictor.scene_probs().data(),
        static_cast<size_t>(k) * 4, "float32", {k});
  std::vector<uint32_t> ids;
  for (const int slot : builder.row_slots()) ids.push_back(cycle->tracks().track_id(slot));
  nlohmann::json meta = {{"cycle", cycle_index},
                         {"rows", rows},
                         {"agent_ids", ids},
                         {"cut", predictor.last_frame().cut},
                         {"lights_on", predictor.last_frame().lights_on}};
  std::ofstream(out / "inputs.json") << inputs.dump(1) << "\n";
  std::ofstream(out / "outputs.json") << outputs.dump(1) << "\n";
  std::ofstream(out / "cycle.json") << meta.dump(1) << "\n";
  return true;
#else
  (void)dir;
  (void)cycle_index;
  return false;
#endif
}

uint64_t Service::declined_no_agents() const {
  return model.core ? model.core->counters().declined_no_agents : 0;
}

nlohmann::json Service::model_json() const {
  nlohmann::json j = nullptr;
  if (!model.core) return j;
  const runtime::ModelPredictorCounters& m = model.core->counters();
  const runtime::SignalHeadCounters& h = model.heads->counters();
  nlohmann::json variants = nlohmann::json::object();
  const auto sizes = model.predictor->sizes();
  for (size_t v = 0; v < sizes.size(); ++v) {
    variants[std::to_string(sizes[v])] = m.runs_per_variant[v];
  }
  j = {{"card", card.name},
       {"numeric", numeric_name(model.numeric)},
       {"scratch_bytes", model.scratch_bytes},
       {"persistent_bytes", model.persistent_bytes},
       {"runs", m.runs},
       {"runs_per_n_max", variants},
       {"declined_no_agents", m.declined_no_agents},
       {"agents_cut", m.agents_cut},
       {"agents_coasting", m.agents_coasting},
       {"index_errors", m.index_errors},
       {"saturated_inputs", m.saturated_inputs},
       {"saturated_map_inputs", m.saturated_map_inputs},
       {"signal_heads", head_table.heads.size()},
       {"head_cycles_unknown", h.heads_unknown},
       {"head_cycles_next_duration_unknown", h.next_duration_unknown},
       {"durations_learned", h.durations_learned}};
  return j;
}

void Service::note_signal(const io::SignalSnapshot& s) {
  if (s.controller_stale == was_stale_) return;
  log_event("signal",
            s.controller_stale ? "controller silent: lights unknown" : "controller alive");
  was_stale_ = s.controller_stale;
}

runtime::CycleResult Service::run_recorded(io::CanLogTimeInput& signals,
                                           const tracks::TrackFrame& frame, int64_t time_ns,
                                           size_t i, size_t total, io::SignalSnapshot* snapshot) {
  signals.poll_until(time_ns);
  signals.snapshot(time_ns, snapshot);
  note_signal(*snapshot);
  begin_cycle(i);
  const runtime::CycleResult r =
      cycle->run(frame, *snapshot, static_cast<uint64_t>(std::llround(frame.timestamp_s * 1e3)));
  publish(r, *snapshot);
  progress(i, total, r);
  return r;
}

void Service::note_deadline(size_t i, const runtime::CycleResult& r) {
  if (r.deadline_event == runtime::DeadlineEvent::kNone) return;  // every cycle but a few
  const runtime::DeadlineMonitor& d = cycle->deadline();
  // Step s of the monitor holds the model to its s-th size (see deadline_monitor.h).
  std::string held = "size " + std::to_string(d.step());
  if (model.predictor && d.step() >= 1 &&
      static_cast<size_t>(d.step()) <= model.predictor->sizes().size()) {
    held = "N_max " + std::to_string(model.predictor->sizes()[static_cast<size_t>(d.step() - 1)]);
  }
  const std::string at = "cycle " + std::to_string(i) + ": ";
  char slow[32];
  std::snprintf(slow, sizeof slow, "%.1f", static_cast<double>(d.last_slow_ns()) * 1e-6);
  const std::string limit = std::to_string(d.deadline_ns() / 1'000'000) + " ms deadline";
  switch (r.deadline_event) {
    case runtime::DeadlineEvent::kNone:
      return;
    case runtime::DeadlineEvent::kStall:
      log_event("deadline", at + "a stall: one model run took " + std::string(slow) +
                                " ms of the " + limit + "; the model goes on");
      return;
    case runtime::DeadlineEvent::kSlowdown:
      log_event(
          "deadline",
          at + "a slowdown: model runs in a row overran the " + limit + " (last " +
              std::string(slow) + " ms): " +
              (d.step() == 0 ? std::string("constant velocity") : "the model held to " + held) +
              ", trying the model every " + std::to_string(d.probe_interval()) + " cycles");
      return;
    case runtime::DeadlineEvent::kRecovered:
      log_event("deadline", at + "the model fits again (" +
                                (d.step() == d.steps() ? std::string("full size") : held) + ")");
      return;
  }
}

void Service::progress(size_t i, size_t total, const runtime::CycleResult& r) {
  note_deadline(i, r);
  if (quiet_ || !(tty_ ? i % 10 == 9 : i % 100 == 99)) return;
  const auto l = cycle->latency(runtime::CycleStage::kTotal);
  std::fprintf(stderr, "%scycle %zu%s%s  agents %d  fragments %d  %zu B  p50 %.2f ms%s",
               tty_ ? "\r" : "", i + 1, total ? "/" : "",
               total ? std::to_string(total).c_str() : "", r.agents, r.fragments, r.bytes,
               static_cast<double>(l.p50_ns) * 1e-6, tty_ ? "" : "\n");
}

int Service::finish(nlohmann::json inputs, const SignalCounts& signal) {
  if (tty_ && !quiet_) std::fprintf(stderr, "\n");
  nlohmann::json signal_json = nlohmann::json::object();
  std::string signal_summary;
  for (const SignalCount& s : signal) {
    signal_json[s.key] = s.n;
    signal_summary += (signal_summary.empty() ? "" : ", ") + std::to_string(s.n) + " " + s.words;
  }
  inputs["signal"] = signal_json;
  inputs["signal_summary"] = signal_summary;
  const runtime::CycleCounters& c = cycle->counters();
  const runtime::TrackTableCounters& t = cycle->tracks().counters();
  nlohmann::json latency;
  for (int s = 0; s < static_cast<int>(runtime::CycleStage::kCount); ++s) {
    const auto stage = static_cast<runtime::CycleStage>(s);
    const runtime::LatencySummary l = cycle->latency(stage);
    latency[runtime::to_string(stage)] = {{"p50_ms", static_cast<double>(l.p50_ns) * 1e-6},
                                          {"p99_ms", static_cast<double>(l.p99_ns) * 1e-6},
                                          {"max_ms", static_cast<double>(l.max_ns) * 1e-6}};
  }
  const runtime::DeadlineCounters& d = cycle->deadline().counters();
  // The model declines a cycle with no agent present: not a failure.
  const uint64_t no_agents = std::min(declined_no_agents(), c.fallback_failed);
  const double per_cycle = c.cycles ? static_cast<double>(c.payload_bytes) / c.cycles : 0.0;
  const ProcessMemory mem = read_process_memory();
  nlohmann::json stats = {
      {"board", board.name},
      {"predictor", cycle->last_predictor()},
      // The model's numeric path (null without a model: --predictor cv).
      {"numeric", model.core ? nlohmann::json(numeric_name(model.numeric)) : nlohmann::json()},
      {"deadline_ms", board.deadline_ms},
      {"cycles", c.cycles},
      {"model_cycles", c.model_cycles},
      {"agents_predicted", c.agents_predicted},
      {"latency", latency},
      {"payload",
       {{"fragments", c.fragments},
        {"bytes", c.payload_bytes},
        {"bytes_per_cycle", per_cycle},
        {"max_fragment_bytes", c.max_fragment_bytes},
        {"mtu", board.mtu},
        {"radio",
         {{"sent", sinks_.radio_counters.sent},
          {"refused", sinks_.radio_counters.refused},
          {"send_failed", sinks_.radio_counters.send_failed}}}}},
      {"fallbacks",
       {{"deadline", c.fallback_deadline},
        {"no_agents", no_agents},
        {"model_failed", c.fallback_failed - no_agents},
        {"no_model", c.fallback_no_model}}},
      {"deadline",
       {{"slow_runs", d.slow_runs},
        {"stalls", d.stalls},
        {"slowdowns", d.slowdowns},
        {"held_smaller", d.held_smaller},
        {"probes", d.probes},
        {"recoveries", d.recoveries},
        {"estimate_ms", static_cast<double>(cycle->deadline().model_estimate_ns()) * 1e-6}}},
      {"drops",
       {{"agents_over_budget", c.agents_dropped_budget},
        {"agents_invalid", c.agents_invalid},
        {"encode_errors", c.encode_errors},
        {"send_failed", c.send_failed},
        {"deadline_overruns", cycle->deadline().counters().overruns},
        {"tracks_rejected_capacity", t.rejected_capacity},
        {"tracks_evicted_for_capacity", t.evicted_for_capacity},
        {"tracks_rejected_duplicate", t.rejected_duplicate},
        {"tracks_rejected_non_finite", t.rejected_non_finite}}},
      {"inputs", inputs},
      {"model", model_json()},
      {"memory",
       {{"peak_rss_kb", mem.peak_rss_kb},
        {"rss_kb", mem.rss_kb},
        {"rss_anon_kb", mem.anon_kb},
        {"rss_file_kb", mem.file_kb}}},
  };

  const uint64_t cv_cycles = c.cycles - c.model_cycles;
  std::string split = std::to_string(c.model_cycles) + " model, " + std::to_string(cv_cycles) +
                      " constant-velocity";
  std::printf("%s summary: %llu cycles (%s), %llu agent predictions\n",
              inputs["mode"].get<std::string>().c_str(), static_cast<unsigned long long>(c.cycles),
              split.c_str(), static_cast<unsigned long long>(c.agents_predicted));
  for (int s = 0; s < static_cast<int>(runtime::CycleStage::kCount); ++s) {
    const auto stage = static_cast<runtime::CycleStage>(s);
    const auto l = cycle->latency(stage);
    std::printf("  %-8s p50 %8.3f ms  p99 %8.3f ms  max %8.3f ms\n", runtime::to_string(stage),
                static_cast<double>(l.p50_ns) * 1e-6, static_cast<double>(l.p99_ns) * 1e-6,
                static_cast<double>(l.max_ns) * 1e-6);
  }
  std::printf("  payload  %llu fragments, %llu bytes (%.0f B/cycle), largest %llu B of MTU %d\n",
              static_cast<unsigned long long>(c.fragments),
              static_cast<unsigned long long>(c.payload_bytes), per_cycle,
              static_cast<unsigned long long>(c.max_fragment_bytes), board.mtu);
  if (sinks_.use_radio) {
    const RadioCounters& radio = sinks_.radio_counters;
    std::printf("  radio    %llu immediate-forward messages sent, %llu refused, %llu failed\n",
                static_cast<unsigned long long>(radio.sent),
                static_cast<unsigned long long>(radio.refused),
                static_cast<unsigned long long>(radio.send_failed));
  }
  std::printf("  signal   %s\n", inputs["signal_summary"].get<std::string>().c_str());
  if (const nlohmann::json m = stats["model"]; !m.is_null()) {
    const bool fixed = model.numeric == runtime::NumericPath::kFixed;
    const std::string saturated =
        fixed ? ", " + std::to_string(m["saturated_inputs"].get<uint64_t>()) +
                    " inputs saturated (map: " +
                    std::to_string(m["saturated_map_inputs"].get<uint64_t>()) + ")"
              : "";
    std::printf(
        "  model    %s (%s): %llu runs, %llu agents coasting (not seen this cycle), %llu cut, "
        "%llu head-cycles masked%s\n",
        m["card"].get<std::string>().c_str(), fixed ? "fixed point" : "float",
        m["runs"].get<unsigned long long>(), m["agents_coasting"].get<unsigned long long>(),
        m["agents_cut"].get<unsigned long long>(),
        m["head_cycles_unknown"].get<unsigned long long>(), saturated.c_str());
  }
  std::printf(
      "  fallback %llu cycles to constant velocity (deadline %llu, no agents %llu, model failed "
      "%llu, no model %llu)\n",
      static_cast<unsigned long long>(c.fallback_deadline + c.fallback_failed +
                                      c.fallback_no_model),
      static_cast<unsigned long long>(c.fallback_deadline),
      static_cast<unsigned long long>(no_agents),
      static_cast<unsigned long long>(c.fallback_failed - no_agents),
      static_cast<unsigned long long>(c.fallback_no_model));
  std::printf(
      "  deadline %llu slow model runs: %llu stalls, %llu slowdowns (%llu cycles held smaller), "
      "%llu probes, %llu recoveries\n",
      static_cast<unsigned long long>(d.slow_runs), static_cast<unsigned long long>(d.stalls),
      static_cast<unsigned long long>(d.slowdowns), static_cast<unsigned long long>(d.held_smaller),
      static_cast<unsigned long long>(d.probes), static_cast<unsigned long long>(d.recoveries));
  std::string drops;
  const auto add_drops = [&drops](const nlohmann::json& counts, const std::string& prefix) {
    for (const auto& [cause, n] : counts.items()) {
      if (n.is_number_unsigned() && n.get<uint64_t>() > 0) {
        drops += " " + prefix + cause + "=" + std::to_string(n.get<uint64_t>());
      }
    }
  };
  add_drops(stats["drops"], "");
  add_drops(inputs["rejected"], "");
  std::printf("  drops   %s\n", drops.empty() ? " none" : drops.c_str());
  std::printf(
      "  memory   %.1f MB peak resident (at the end %.1f MB: %.1f MB anonymous, %.1f MB "
      "of files)\n",
      static_cast<double>(mem.peak_rss_kb) / 1024, static_cast<double>(mem.rss_kb) / 1024,
      static_cast<double>(mem.anon_kb) / 1024, static_cast<double>(mem.file_kb) / 1024);
  if (!stats_json_.empty()) {
    fs::create_directories(fs::absolute(stats_json_).parent_path());
    std::ofstream(stats_json_) << stats.dump(2) << "\n";
  }
  return 0;
}

bool Service::setup_radio(const std::string& where) {
  std::string host = where, error;
  uint16_t port = 1516;  // RSU 4.1's immediate-forward port
  if (where.find(':') != std::string::npos && !split_host_port(where, &host, &port)) {
    return fail("--radio " + where + ": want HOST or HOST:PORT");
  }
  if (!sinks_.radio_message.configure(radio_config(board.radio), &error)) {
    return fail(board.name + ": [radio]: " + error);
  }
  if (static_cast<size_t>(board.mtu) > sinks_.radio_message.max_fragment_bytes()) {
    return fail("--radio: an MTU of " + std::to_string(board.mtu) +
                " bytes does not fit one immediate-forward message (at most " +
                std::to_string(sinks_.radio_message.max_fragment_bytes()) + ")");
  }
  if (!sinks_.radio.open_sender(host, port, &error)) return fail("--radio " + where + ": " + error);
  sinks_.use_radio = true;
  return true;
}

bool Service::fail(const std::string& error) {
  log_event("error", error);
  return false;
}

}  // namespace i2x::rsu_app
