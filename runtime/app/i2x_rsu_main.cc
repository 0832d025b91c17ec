// i2x-rsu: the roadside unit's prediction service.
//
//   i2x-rsu replay --recording DIR [common options] [--realtime]
//   i2x-rsu live   (--tracks-udp HOST:PORT | --tracks CSV)
//                  (--can IFACE | --serial DEV[:BAUD] | --tscbm HOST:PORT) [common options]
//   i2x-rsu live   --recording-clock --tracks CSV --can IFACE [common options]
//                  (a recording against its controller log replayed onto CAN: HIL tests)
//   common: [--board NAME | --profile FILE] [--capture FILE] [--udp HOST:PORT]
//           [--stats-json FILE] [--rsu-id N] [--quiet]
//           [--predictor model|cv] [--model-card FILE] [--map FILE] [--signal-heads CSV]
//
// The predictor is the committed I2XTraj-RT, generated at build time, unless
// `--predictor cv`; the deadline monitor still falls back to constant velocity
// for a cycle that would overrun, and counts it. The model needs the map JSON
// and the intersection's traffic-light CSV (stop lines, see
// runtime/include/i2x/runtime/signal_heads.h); replay takes both from the
// recording folder.
//
// `replay` runs a recorded scene (a V2X-Seq tracks CSV and the controller's
// candump log) through the same cycle the RSU runs live, in the log's time, at
// the recording's pace or as fast as possible. `live` ticks at the board's
// period on the monotonic clock, taking the newest perception frame and the
// signal controller's state at each tick. Options may also come from a TOML
// file (--config), one key per option under [replay] or [live].
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "i2x/io/can_log_time_input.h"
#include "i2x/io/candump.h"
#include "i2x/io/dbc.h"
#include "i2x/io/signal_inputs.h"
#include "i2x/io/socketcan_source.h"
#include "i2x/io/udp_socket.h"
#include "i2x/payload/capture.h"
#include "i2x/runtime/board_profile.h"
#include "i2x/runtime/model_predictor.h"
#include "i2x/runtime/rsu_cycle.h"
#include "i2x/runtime/scene_builder.h"
#include "i2x/runtime/signal_heads.h"
#include "i2x/tracks/track_feed.h"
#include "i2x/tracks/tracks_csv.h"
#ifdef I2X_HAVE_I2XTRAJ_RT
#include "i2xtraj_rt_sizes.h"
#endif

namespace fs = std::filesystem;
using namespace i2x;

namespace {

volatile std::sig_atomic_t g_stop = 0;
void request_stop(int) { g_stop = 1; }

void log_event(const char* what, const std::string& detail) {
  std::fprintf(stderr, "i2x-rsu: %s: %s\n", what, detail.c_str());
}

std::string join_sizes(std::span<const int> sizes) {
  std::string text;
  for (const int n : sizes) text += (text.empty() ? "" : "/") + std::to_string(n);
  return text;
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

struct CommonOptions {
  std::string board = "host-x86_64";
  std::string profile;
  std::string dbc;
  std::string capture;
  std::string udp;
  std::string stats_json;
  bool quiet = false;
  uint32_t rsu_id = 1;
  std::string predictor = "model";
  int deadline_ms = 0;  // 0: the board profile's
  std::string model_card;
  std::string map;
  std::string signal_heads;
};

void add_common_options(CLI::App* app, CommonOptions* o) {
  app->add_option("--board", o->board, "Board profile name (boards/profiles/NAME.toml)");
  app->add_option("--profile", o->profile, "Board profile file (instead of --board)");
  app->add_option("--dbc", o->dbc, "DBC of the controller's CAN frames");
  app->add_option("--capture", o->capture, "Write every payload fragment to this capture file");
  app->add_option("--udp", o->udp, "Send every payload fragment to HOST:PORT");
  app->add_option("--stats-json", o->stats_json, "Write the run's statistics as JSON");
  app->add_option("--rsu-id", o->rsu_id, "RSU id in every payload");
  app->add_flag("--quiet", o->quiet, "No progress line");
  app->add_option("--predictor", o->predictor,
                  "model (the generated I2XTraj-RT; default) or cv (constant velocity only)")
      ->check(CLI::IsMember({"model", "cv"}));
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
}

#ifdef I2X_HAVE_I2XTRAJ_RT
// The committed model at every generated size (models/), one weights blob:
// each cycle runs the smallest that holds the agents present.
using ModelPredictor = models::WithI2xTrajRtSizes<runtime::GeneratedModelPredictor>;
#endif

// Fans each fragment out to the capture file and the UDP socket, when set.
class FragmentSinks : public runtime::PayloadSink {
 public:
  payload::CaptureWriter capture;
  io::UdpSocket udp;
  bool use_capture = false;
  bool use_udp = false;
  bool send(std::span<const uint8_t> fragment) override {
    bool ok = true;
    if (use_capture) ok = capture.write(fragment) && ok;
    if (use_udp) ok = udp.send(fragment) && ok;
    return ok;
  }
};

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

nlohmann::json can_codec_json(const io::SignalCanCodec& codec) {
  nlohmann::json j;
  for (int e = 0; e < static_cast<int>(io::CanError::kCount); ++e) {
    const auto cause = static_cast<io::CanError>(e);
    j[io::to_string(cause)] = codec.count(cause);
  }
  return j;
}

// One count of the signal input: its key under --stats-json's inputs.signal
// and the words after it on the summary's "signal" line.
struct SignalCount {
  const char* key;
  const char* words;
  uint64_t n;
};
using SignalCounts = std::vector<SignalCount>;

// A CAN feed's counts (replay, live on the recording clock).
SignalCounts can_feed_signal_counts(const io::CanFeedCounters& c) {
  return {{"can_frames", "CAN frames", c.frames},
          {"group_updates", "group updates", c.group_updates},
          {"heartbeats", "heartbeats", c.heartbeats}};
}

// What both modes share: the board, the sinks, the cycle, the summary.
class Service {
 public:
  bool setup(const CommonOptions& o) {
    std::string error;
    const std::string profile_path =
        o.profile.empty() ? std::string(I2X_SOURCE_DIR) + "/boards/profiles/" + o.board + ".toml"
                          : o.profile;
    if (!runtime::load_board_profile(profile_path, &board, &error)) return fail(error);
    if (board.numeric == runtime::NumericPath::kFixed) {
      return fail(board.name + ": the fixed-point path is not built yet; use a float profile");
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
    config.encoder.max_agents = board.n_max;
    config.encoder.dt_s = config.dt_s;
    if (o.deadline_ms > 0) board.deadline_ms = o.deadline_ms;
    config.deadline_ns = static_cast<int64_t>(board.deadline_ms) * 1'000'000;
    runtime::Predictor* predictor = nullptr;
    if (o.predictor == "model") {
      if (!setup_model(o, &config, &predictor)) return false;
    }
    cycle = std::make_unique<runtime::RsuCycle>(config, predictor, &sinks_);
    quiet_ = o.quiet;
    stats_json_ = o.stats_json;
    tty_ = isatty(STDERR_FILENO);
    return true;
  }

  bool setup_model(const CommonOptions& o, runtime::RsuCycleConfig* config,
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
    builder = std::make_unique<runtime::SceneBuilder>(card);
    if (!builder->build_map(map, head_table.heads, &error)) return fail(error);
    heads = std::make_unique<runtime::SignalHeadStates>(
        head_table, static_cast<float>(card.constants.light_horizon_s));
    model = std::make_unique<ModelPredictor>(builder.get(), heads.get(), board.n_max, config->dt_s);
    if (!model->init(&error)) return fail(error);
    const runtime::MapStats& ms = builder->map_stats();
    log_event("model", card.name + ": " + std::to_string(ms.segments) + " lane segments (" +
                           std::to_string(ms.segments_cut) + " cut), " + std::to_string(ms.heads) +
                           " signal heads (" + std::to_string(ms.heads_cut) +
                           " cut), generated for N_max " + join_sizes(model->variant_sizes()));
    *predictor = model.get();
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

  // The model's last frame and outputs, for --dump-inputs.
  bool dump_inputs(const fs::path& dir, size_t cycle_index) {
#ifdef I2X_HAVE_I2XTRAJ_RT
    if (!model) return false;
    const fs::path out = dir / ("cycle_" + std::to_string(cycle_index));
    fs::create_directories(out);
    // The exporter's golden layout: inputs.json / outputs.json manifests of raw files.
    nlohmann::json inputs = nlohmann::json::array(), outputs = nlohmann::json::array();
    const int rows = builder->rows();
    const int n_max = card.sizes.n_max;
    const auto write = [&](nlohmann::json* manifest, const std::string& name,
                           const std::string& file, const void* data, size_t bytes,
                           const char* dtype, std::vector<int> shape) {
      std::ofstream(out / file, std::ios::binary)
          .write(static_cast<const char*>(data), static_cast<std::streamsize>(bytes));
      manifest->push_back({{"name", name}, {"dtype", dtype}, {"shape", shape}, {"file", file}});
    };
    for (const auto& t : builder->tensors()) {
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
    write(&outputs, "traj_map", "out_traj_map.bin", model->traj_map().data(),
          static_cast<size_t>(rows) * static_cast<size_t>(k * tf * 2) * 4, "float32",
          {rows, k, tf, 2});
    write(&outputs, "agent_probs", "out_agent_probs.bin", model->agent_probs().data(),
          static_cast<size_t>(rows) * static_cast<size_t>(k) * 4, "float32", {rows, k});
    write(&outputs, "scene_probs", "out_scene_probs.bin", model->scene_probs().data(),
          static_cast<size_t>(k) * 4, "float32", {k});
    std::vector<uint32_t> ids;
    for (const int slot : builder->row_slots()) ids.push_back(cycle->tracks().track_id(slot));
    nlohmann::json meta = {{"cycle", cycle_index},
                           {"rows", rows},
                           {"agent_ids", ids},
                           {"cut", model->last_frame().cut},
                           {"lights_on", model->last_frame().lights_on}};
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

  nlohmann::json model_json() const {
    nlohmann::json j = nullptr;
#ifdef I2X_HAVE_I2XTRAJ_RT
    if (!model) return j;
    const runtime::ModelPredictorCounters& m = model->counters();
    const runtime::SignalHeadCounters& h = heads->counters();
    nlohmann::json variants = nlohmann::json::object();
    const auto sizes = model->variant_sizes();
    for (size_t v = 0; v < sizes.size(); ++v) {
      variants[std::to_string(sizes[v])] = m.runs_per_variant[v];
    }
    j = {{"card", card.name},
         {"runs", m.runs},
         {"runs_per_n_max", variants},
         {"declined_no_agents", m.declined_no_agents},
         {"agents_cut", m.agents_cut},
         {"agents_coasting", m.agents_coasting},
         {"index_errors", m.index_errors},
         {"signal_heads", head_table.heads.size()},
         {"head_cycles_unknown", h.heads_unknown},
         {"head_cycles_next_duration_unknown", h.next_duration_unknown},
         {"durations_learned", h.durations_learned}};
#endif
    return j;
  }

  // One log line when the controller goes silent or comes back.
  void note_signal(const io::SignalSnapshot& s) {
    if (s.controller_stale == was_stale_) return;
    log_event("signal",
              s.controller_stale ? "controller silent: lights unknown" : "controller alive");
    was_stale_ = s.controller_stale;
  }

  void progress(size_t i, size_t total, const runtime::CycleResult& r) {
    if (quiet_ || !(tty_ ? i % 10 == 9 : i % 100 == 99)) return;
    const auto l = cycle->latency(runtime::CycleStage::kTotal);
    std::fprintf(stderr, "%scycle %zu%s%s  agents %d  fragments %d  %zu B  p50 %.2f ms%s",
                 tty_ ? "\r" : "", i + 1, total ? "/" : "",
                 total ? std::to_string(total).c_str() : "", r.agents, r.fragments, r.bytes,
                 static_cast<double>(l.p50_ns) * 1e-6, tty_ ? "" : "\n");
  }

  // Prints the summary and writes --stats-json; `inputs` describes the
  // inputs, `signal` counts the signal input.
  int finish(nlohmann::json inputs, const SignalCounts& signal) {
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
    const double per_cycle = c.cycles ? static_cast<double>(c.payload_bytes) / c.cycles : 0.0;
    nlohmann::json stats = {
        {"board", board.name},
        {"predictor", cycle->last_predictor()},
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
          {"mtu", board.mtu}}},
        {"fallbacks",
         {{"deadline", c.fallback_deadline},
          {"model_failed", c.fallback_failed},
          {"no_model", c.fallback_no_model}}},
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
    };

    const uint64_t cv_cycles = c.cycles - c.model_cycles;
    std::string split = std::to_string(c.model_cycles) + " model, " + std::to_string(cv_cycles) +
                        " constant-velocity";
    std::printf("%s summary: %llu cycles (%s), %llu agent predictions\n",
                inputs["mode"].get<std::string>().c_str(),
                static_cast<unsigned long long>(c.cycles), split.c_str(),
                static_cast<unsigned long long>(c.agents_predicted));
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
    std::printf("  signal   %s\n", inputs["signal_summary"].get<std::string>().c_str());
    if (const nlohmann::json m = stats["model"]; !m.is_null()) {
      std::printf(
          "  model    %s: %llu runs, %llu agents coasting (not seen this cycle), %llu cut, "
          "%llu head-cycles masked\n",
          m["card"].get<std::string>().c_str(), m["runs"].get<unsigned long long>(),
          m["agents_coasting"].get<unsigned long long>(), m["agents_cut"].get<unsigned long long>(),
          m["head_cycles_unknown"].get<unsigned long long>());
    }
    std::printf(
        "  fallback %llu cycles to constant velocity (deadline %llu, model failed %llu, "
        "no model %llu)\n",
        static_cast<unsigned long long>(c.fallback_deadline + c.fallback_failed +
                                        c.fallback_no_model),
        static_cast<unsigned long long>(c.fallback_deadline),
        static_cast<unsigned long long>(c.fallback_failed),
        static_cast<unsigned long long>(c.fallback_no_model));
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
    if (!stats_json_.empty()) {
      fs::create_directories(fs::absolute(stats_json_).parent_path());
      std::ofstream(stats_json_) << stats.dump(2) << "\n";
    }
    return 0;
  }

  runtime::BoardProfile board;
  runtime::ModelCard card;
  runtime::SignalHeadTable head_table;
  std::unique_ptr<runtime::SceneBuilder> builder;
  std::unique_ptr<runtime::SignalHeadStates> heads;
#ifdef I2X_HAVE_I2XTRAJ_RT
  std::unique_ptr<ModelPredictor> model;
#endif
  std::unique_ptr<runtime::RsuCycle> cycle;

 private:
  bool fail(const std::string& error) {
    log_event("error", error);
    return false;
  }
  FragmentSinks sinks_;
  bool quiet_ = false, tty_ = false, was_stale_ = true;
  std::string stats_json_;
};

// ---------------------------------------------------------------- replay

struct ReplayOptions {
  CommonOptions common;
  std::string recording, tracks, can_log;
  bool realtime = false;
  int max_cycles = 0;
  std::string dump_inputs;
  std::vector<size_t> dump_cycles;
};

int run_replay(const ReplayOptions& o) {
  std::string tracks_path = o.tracks, can_path = o.can_log;
  if (!o.recording.empty()) {
    const fs::path dir(o.recording);
    // Roadside perception sees noisy, gappy tracks: prefer them when recorded.
    if (tracks_path.empty()) {
      tracks_path = fs::exists(dir / "tracks_observed.csv") ? (dir / "tracks_observed.csv").string()
                                                            : (dir / "tracks.csv").string();
    }
    if (can_path.empty()) can_path = (dir / "can.log").string();
  }
  CommonOptions common = o.common;
  if (!o.recording.empty()) {
    const fs::path dir(o.recording);
    if (common.map.empty() && fs::exists(dir / "map.json"))
      common.map = (dir / "map.json").string();
    if (common.signal_heads.empty() && fs::exists(dir / "traffic_lights.csv")) {
      common.signal_heads = (dir / "traffic_lights.csv").string();
    }
  }
  if (tracks_path.empty() || can_path.empty()) {
    log_event("error", "give --recording DIR, or both --tracks and --can");
    return 2;
  }
  Service service;
  if (!service.setup(common)) return 2;

  std::string error;
  tracks::TracksCsvReplay replay;
  if (!replay.load(tracks_path, &error)) {
    log_event("error", error);
    return 1;
  }
  const tracks::CsvCounters& csv = replay.counters();
  if (csv.bad_rows + csv.non_finite + csv.duplicate_id > 0) {
    log_event("tracks", std::to_string(csv.bad_rows + csv.non_finite + csv.duplicate_id) +
                            " rows dropped while loading " + tracks_path);
  }
  auto can_source =
      io::CandumpReplaySource::open(can_path, io::ReplayPacing::kAsFastAsPossible, &error);
  if (!can_source) {
    log_event("error", error);
    return 1;
  }
  auto codec = load_codec(o.common.dbc, &error);
  if (!codec) {
    log_event("error", error);
    return 1;
  }
  io::CanLogTimeInput signals(&*can_source, std::move(*codec));

  const size_t frames = replay.frame_count();
  const size_t cycles =
      o.max_cycles > 0 ? std::min<size_t>(frames, static_cast<size_t>(o.max_cycles)) : frames;
  const runtime::BoardProfile& board = service.board;
  std::fprintf(
      stderr, "i2x-rsu replay: %s, %zu cycles, board %s (N_max %d, MTU %d, deadline %d ms)\n",
      tracks_path.c_str(), cycles, board.name.c_str(), board.n_max, board.mtu, board.deadline_ms);
  std::signal(SIGINT, request_stop);
  std::signal(SIGTERM, request_stop);
  io::SignalSnapshot snapshot;
  const auto wall_start = std::chrono::steady_clock::now();
  for (size_t i = 0; i < cycles && !g_stop; ++i) {
    const tracks::TrackFrame& frame = replay.frame(i);
    const auto time_ns = static_cast<int64_t>(std::llround(frame.timestamp_s * 1e9));
    if (o.realtime) {
      std::this_thread::sleep_until(wall_start + std::chrono::milliseconds(board.period_ms) *
                                                     static_cast<int64_t>(i));
    }
    signals.poll_until(time_ns);
    signals.snapshot(time_ns, &snapshot);
    service.note_signal(snapshot);
    const runtime::CycleResult r = service.cycle->run(
        frame, snapshot, static_cast<uint64_t>(std::llround(frame.timestamp_s * 1e3)));
    service.progress(i, cycles, r);
    // Debug only, outside the cycle: the model's inputs and outputs of this cycle.
    if (!o.dump_inputs.empty() &&
        std::find(o.dump_cycles.begin(), o.dump_cycles.end(), i) != o.dump_cycles.end()) {
      if (!r.used_model || !service.dump_inputs(o.dump_inputs, i)) {
        log_event("dump", "cycle " + std::to_string(i) + " did not run the model: not dumped");
      }
    }
  }

  nlohmann::json rejected = can_codec_json(signals.codec());
  for (int e = 0; e < static_cast<int>(io::CandumpError::kCount); ++e) {
    const auto cause = static_cast<io::CandumpError>(e);
    rejected[std::string("log_") + io::to_string(cause)] = can_source->count(cause);
  }
  rejected["csv_bad_rows"] = csv.bad_rows;
  rejected["csv_non_finite"] = csv.non_finite;
  rejected["csv_duplicate_id"] = csv.duplicate_id;
  rejected["csv_unknown_type"] = csv.unknown_type;
  return service.finish(
      {
          {"mode", "replay"},
          {"tracks_file", tracks_path},
          {"can_log", can_path},
          {"rejected", rejected},
      },
      can_feed_signal_counts(signals.counters()));
}

// ---------------------------------------------------------------- live

struct LiveOptions {
  CommonOptions common;
  std::string tracks_udp, tracks_csv, can, serial, tscbm, tscbm_mapping;
  double duration_s = 0.0;
  bool recording_clock = false;
};

// The signal controller, whichever way it is connected.
struct LiveSignals {
  io::SignalTracker tracker;
  std::optional<io::SignalCanCodec> codec;
  std::optional<io::SocketCanSource> socketcan;
  std::unique_ptr<io::CanSignalInput> can;
  std::unique_ptr<io::SerialSignalInput> serial;
  io::SerialPortConfig serial_config;
  io::UdpSocket tscbm_socket;
  std::optional<io::TscbmDecoder> tscbm_decoder;
  std::unique_ptr<io::TscbmSignalInput> tscbm;
  uint64_t items = 0, groups = 0, failures = 0;

  void poll(int64_t now_ns) {
    io::PollResult r;
    if (can) r = can->poll(now_ns);
    if (serial) {
      // A hung-up line is reopened between cycles; the tracker flags the gap.
      if (!serial->connected()) {
        std::string ignored;
        serial->connect(serial_config, &ignored);
      }
      if (serial->connected()) r = serial->poll(now_ns);
    }
    if (tscbm) r = tscbm->poll(now_ns);
    items += static_cast<uint64_t>(r.items);
    groups += static_cast<uint64_t>(r.groups);
    failures += r.failed ? 1 : 0;
  }

  nlohmann::json rejected() const {
    nlohmann::json j;
    if (codec) j = can_codec_json(*codec);
    if (socketcan) {
      for (int e = 0; e < static_cast<int>(io::SocketCanError::kCount); ++e) {
        const auto cause = static_cast<io::SocketCanError>(e);
        j[std::string("socketcan_") + io::to_string(cause)] = socketcan->count(cause);
      }
    }
    if (tscbm_decoder) {
      for (int e = 0; e < static_cast<int>(io::TscbmError::kCount); ++e) {
        const auto cause = static_cast<io::TscbmError>(e);
        j[std::string("tscbm_") + io::to_string(cause)] = tscbm_decoder->count(cause);
      }
    }
    return j;
  }
};

bool open_signals(const LiveOptions& o, LiveSignals* s, std::string* error) {
  const int chosen = !o.can.empty() + !o.serial.empty() + !o.tscbm.empty();
  if (chosen != 1) {
    *error = "give exactly one of --can IFACE, --serial DEV[:BAUD], --tscbm HOST:PORT";
    return false;
  }
  if (!o.can.empty() || !o.serial.empty()) {
    s->codec = load_codec(o.common.dbc, error);
    if (!s->codec) return false;
  }
  if (!o.can.empty()) {
    io::SocketCanConfig config;
    config.interface = o.can;
    const auto ids = s->codec->ids();
    config.ids.assign(ids.begin(), ids.end());
    s->socketcan = io::SocketCanSource::open(config, error);
    if (!s->socketcan) return false;
    s->can = std::make_unique<io::CanSignalInput>(*s->socketcan, *s->codec, s->tracker);
    return true;
  }
  if (!o.serial.empty()) {
    s->serial_config.path = o.serial;
    const auto colon = o.serial.rfind(':');
    if (colon != std::string::npos) {
      s->serial_config.path = o.serial.substr(0, colon);
      s->serial_config.baud = std::stoi(o.serial.substr(colon + 1));
    }
    s->serial = std::make_unique<io::SerialSignalInput>(*s->codec, s->tracker);
    return s->serial->connect(s->serial_config, error);
  }
  std::string host;
  uint16_t port = 0;
  if (!split_host_port(o.tscbm, &host, &port)) {
    *error = "--tscbm " + o.tscbm + ": want HOST:PORT";
    return false;
  }
  std::vector<io::TscbmMapping> mapping = io::one_to_one_tscbm_mapping();
  if (!o.tscbm_mapping.empty() && !io::load_tscbm_mapping(o.tscbm_mapping, &mapping, error)) {
    return false;
  }
  s->tscbm_decoder = io::TscbmDecoder::create(mapping, error);
  if (!s->tscbm_decoder) return false;
  if (!s->tscbm_socket.open_receiver(host, port, error)) return false;
  s->tscbm = std::make_unique<io::TscbmSignalInput>(s->tscbm_socket, *s->tscbm_decoder, s->tracker);
  return true;
}

int64_t monotonic_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// Puts a live source's kernel receive times (wall clock) on a recording's
// clock: the first frame received is taken to have been sent at `first_ns`.
class RecordingClockSource : public io::CanFrameSource {
 public:
  RecordingClockSource(io::CanFrameSource* source, int64_t first_ns)
      : source_(source), first_ns_(first_ns) {}
  io::ReadStatus read(io::CanFrame* frame) override {
    const io::ReadStatus status = source_->read(frame);
    if (status != io::ReadStatus::kFrame) return status;
    if (!started_) {
      epoch_wall_ns_ = frame->timestamp_ns;
      started_ = true;
    }
    frame->timestamp_ns += first_ns_ - epoch_wall_ns_;
    return status;
  }
  bool started() const { return started_; }
  int64_t epoch_wall_ns() const { return epoch_wall_ns_; }

 private:
  io::CanFrameSource* source_;
  int64_t first_ns_;
  int64_t epoch_wall_ns_ = 0;
  bool started_ = false;
};

// live --recording-clock: a recorded scene (tracks CSV) against a controller
// replaying its log onto SocketCAN (canplayer). Its first frame starts the
// recording's clock; ticks fall on the CSV's timestamps on that clock and
// frames count at their kernel receive times, so the run is a function of
// what arrived when, and `replay` of the same tracks with the received frames
// (candump -L) gives the same cycles, bit for bit up to the float arithmetic.
int run_live_recording_clock(const LiveOptions& o) {
  if (o.tracks_csv.empty() || o.can.empty()) {
    log_event("error", "--recording-clock needs --tracks CSV and --can IFACE");
    return 2;
  }
  Service service;
  if (!service.setup(o.common)) return 2;
  std::string error;
  tracks::TracksCsvReplay csv;
  if (!csv.load(o.tracks_csv, &error) || csv.frame_count() == 0) {
    log_event("error", error.empty() ? o.tracks_csv + ": no frames" : error);
    return 1;
  }
  auto codec = load_codec(o.common.dbc, &error);
  if (!codec) {
    log_event("error", error);
    return 1;
  }
  io::SocketCanConfig config;
  config.interface = o.can;
  const auto ids = codec->ids();
  config.ids.assign(ids.begin(), ids.end());
  auto socketcan = io::SocketCanSource::open(config, &error);
  if (!socketcan) {
    log_event("error", error);
    return 1;
  }
  const auto first_ns = static_cast<int64_t>(std::llround(csv.frame(0).timestamp_s * 1e9));
  RecordingClockSource source(&*socketcan, first_ns);
  io::CanLogTimeInput signals(&source, std::move(*codec));

  std::signal(SIGINT, request_stop);
  std::signal(SIGTERM, request_stop);
  const runtime::BoardProfile& board = service.board;
  std::fprintf(stderr,
               "i2x-rsu live: board %s (N_max %d, MTU %d, deadline %d ms), recording clock: "
               "waiting for the first frame on %s\n",
               board.name.c_str(), board.n_max, board.mtu, board.deadline_ms, o.can.c_str());
  const auto wait_start = std::chrono::steady_clock::now();
  while (!g_stop && !source.started()) {
    if (o.duration_s > 0 && std::chrono::steady_clock::now() - wait_start >
                                std::chrono::duration<double>(o.duration_s)) {
      log_event("error", "no CAN frame on " + o.can + " within --duration");
      return 1;
    }
    // Reads one frame (held by the input: it lies after this "time").
    if (socketcan->wait_readable(100)) signals.poll_until(std::numeric_limits<int64_t>::min());
  }
  const std::chrono::system_clock::time_point epoch{
      std::chrono::duration_cast<std::chrono::system_clock::duration>(
          std::chrono::nanoseconds(source.epoch_wall_ns()))};
  io::SignalSnapshot snapshot;
  const size_t cycles = csv.frame_count();
  // How late each tick woke: sized before the loop, summarised after it.
  std::vector<int64_t> late(cycles, 0);
  size_t ran = 0;
  uint64_t late_over_period = 0;
  for (size_t i = 0; i < cycles && !g_stop; ++i) {
    const tracks::TrackFrame& frame = csv.frame(i);
    const auto time_ns = static_cast<int64_t>(std::llround(frame.timestamp_s * 1e9));
    if (o.duration_s > 0 && static_cast<double>(time_ns - first_ns) * 1e-9 > o.duration_s) break;
    const auto tick = epoch + std::chrono::duration_cast<std::chrono::system_clock::duration>(
                                  std::chrono::nanoseconds(time_ns - first_ns));
    std::this_thread::sleep_until(tick);
    const int64_t late_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                std::chrono::system_clock::now() - tick)
                                .count();
    late[ran++] = late_ns;
    if (late_ns > static_cast<int64_t>(board.period_ms) * 1'000'000) ++late_over_period;
    signals.poll_until(time_ns);
    signals.snapshot(time_ns, &snapshot);
    service.note_signal(snapshot);
    const runtime::CycleResult r = service.cycle->run(
        frame, snapshot, static_cast<uint64_t>(std::llround(frame.timestamp_s * 1e3)));
    service.progress(i, cycles, r);
  }

  const double last_late_ms = ran ? static_cast<double>(late[ran - 1]) * 1e-6 : 0.0;
  std::sort(late.begin(), late.begin() + static_cast<std::ptrdiff_t>(ran));

  nlohmann::json rejected = can_codec_json(signals.codec());
  for (int e = 0; e < static_cast<int>(io::SocketCanError::kCount); ++e) {
    const auto cause = static_cast<io::SocketCanError>(e);
    rejected[std::string("socketcan_") + io::to_string(cause)] = socketcan->count(cause);
  }
  return service.finish(
      {
          {"mode", "live"},
          {"clock", "recording"},
          {"tracks", o.tracks_csv},
          {"perception_frames", ran},
          {"ticks_late_ms",
           {{"p50", ran ? static_cast<double>(late[ran / 2]) * 1e-6 : 0.0},
            {"max", ran ? static_cast<double>(late[ran - 1]) * 1e-6 : 0.0},
            {"last", last_late_ms}}},
          {"ticks_late_over_period", late_over_period},
          {"rejected", rejected},
      },
      can_feed_signal_counts(signals.counters()));
}

int run_live(const LiveOptions& o) {
  if (o.recording_clock) return run_live_recording_clock(o);
  if (o.tracks_udp.empty() == o.tracks_csv.empty()) {
    log_event("error", "give exactly one of --tracks-udp HOST:PORT, --tracks CSV");
    return 2;
  }
  Service service;
  if (!service.setup(o.common)) return 2;
  std::string error;
  LiveSignals signals;
  if (!open_signals(o, &signals, &error)) {
    log_event("error", error);
    return 1;
  }
  // Perception: a UDP feed (the newest frame of each tick), or a tracks CSV
  // played one frame per tick (a recorded perception stack).
  io::UdpSocket feed_socket;
  tracks::TrackFeedDecoder feed;
  tracks::TracksCsvReplay csv;
  if (!o.tracks_udp.empty()) {
    std::string host;
    uint16_t port = 0;
    if (!split_host_port(o.tracks_udp, &host, &port) ||
        !feed_socket.open_receiver(host, port, &error)) {
      log_event("error",
                "--tracks-udp " + o.tracks_udp + ": " + (error.empty() ? "want HOST:PORT" : error));
      return 1;
    }
  } else if (!csv.load(o.tracks_csv, &error)) {
    log_event("error", error);
    return 1;
  }
  std::vector<uint8_t> datagram(tracks::TrackFeedDecoder::kMaxDatagram);
  auto frame = std::make_unique<tracks::TrackFrame>();
  auto decoded = std::make_unique<tracks::TrackFrame>();
  const tracks::TrackFrame empty_frame{};

  std::signal(SIGINT, request_stop);
  std::signal(SIGTERM, request_stop);
  const runtime::BoardProfile& board = service.board;
  std::fprintf(stderr, "i2x-rsu live: board %s (N_max %d, MTU %d, period %d ms, deadline %d ms)\n",
               board.name.c_str(), board.n_max, board.mtu, board.period_ms, board.deadline_ms);
  const auto period = std::chrono::milliseconds(board.period_ms);
  const auto start = std::chrono::steady_clock::now();
  io::SignalSnapshot snapshot;
  uint64_t frames_in = 0, ticks_without_frame = 0;
  for (size_t i = 0; !g_stop; ++i) {
    const auto tick = start + period * static_cast<int64_t>(i);
    if (o.duration_s > 0 && tick - start > std::chrono::duration<double>(o.duration_s)) break;
    std::this_thread::sleep_until(tick);
    const int64_t now_ns = monotonic_ns();
    signals.poll(now_ns);
    signals.tracker.snapshot(now_ns, &snapshot);
    service.note_signal(snapshot);

    const tracks::TrackFrame* current = &empty_frame;
    if (!o.tracks_udp.empty()) {
      bool got = false;
      // Bounded: at most a few datagrams per tick; the newest accepted wins.
      for (int d = 0; d < 16; ++d) {
        const size_t n = feed_socket.receive(datagram);
        if (n == 0) break;
        if (feed.decode({datagram.data(), n}, decoded.get()) == tracks::FeedStatus::kAccepted) {
          std::swap(frame, decoded);
          got = true;
        }
      }
      if (got) current = frame.get();
    } else {
      const tracks::TrackFrame* next = csv.next();
      if (!next) break;  // the recording has ended
      current = next;
    }
    if (current == &empty_frame) {
      ++ticks_without_frame;
    } else {
      ++frames_in;
    }
    const auto wall_ms =
        static_cast<uint64_t>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                  std::chrono::system_clock::now().time_since_epoch())
                                  .count());
    const runtime::CycleResult r = service.cycle->run(*current, snapshot, wall_ms);
    service.progress(i, 0, r);
  }

  nlohmann::json rejected = signals.rejected();
  if (!o.tracks_udp.empty()) {
    const tracks::FeedCounters& fc = feed.counters();
    for (int s = 1; s < tracks::kFeedStatusCount; ++s) {
      rejected[std::string("feed_") +
               tracks::feed_status_name(static_cast<tracks::FeedStatus>(s))] =
          fc.frames[static_cast<size_t>(s)];
    }
    rejected["feed_tracks_non_finite"] = fc.tracks_non_finite;
    rejected["feed_tracks_duplicate_id"] = fc.tracks_duplicate_id;
  }
  return service.finish(
      {
          {"mode", "live"},
          {"tracks", o.tracks_udp.empty() ? o.tracks_csv : "udp " + o.tracks_udp},
          {"perception_frames", frames_in},
          {"ticks_without_frame", ticks_without_frame},
          {"rejected", rejected},
      },
      {{"items", "controller messages", signals.items},
       {"group_updates", "group updates", signals.groups},
       {"failures", "input failures", signals.failures}});
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"i2x-rsu: infrastructure-side joint trajectory prediction for V2X"};
  app.set_config("--config", "", "TOML file with option values ([replay] or [live] section)");
  app.require_subcommand(1);

  ReplayOptions replay;
  CLI::App* r = app.add_subcommand("replay", "Run a recorded scene (tracks CSV + candump log)");
  r->add_option("--recording", replay.recording,
                "Recording folder (tracks_observed.csv or tracks.csv, can.log)");
  r->add_option("--tracks", replay.tracks, "V2X-Seq tracks CSV (overrides the recording's)");
  r->add_option("--can", replay.can_log, "Controller candump log (overrides the recording's)");
  r->add_option("--max-cycles", replay.max_cycles, "Stop after this many cycles");
  r->add_flag("--realtime", replay.realtime,
              "Pace cycles at the board's period (default: as fast as possible)");
  r->add_option("--dump-inputs", replay.dump_inputs,
                "Debug: write the model's input and output tensors of --dump-cycles to DIR");
  r->add_option("--dump-cycles", replay.dump_cycles, "Cycles (0-based) to dump, e.g. 50,150,300")
      ->delimiter(',');
  add_common_options(r, &replay.common);

  LiveOptions live;
  CLI::App* l = app.add_subcommand("live", "Run at the board's period on live inputs");
  l->add_option("--tracks-udp", live.tracks_udp, "Listen for the track feed on HOST:PORT");
  l->add_option("--tracks", live.tracks_csv, "Play a tracks CSV, one frame per period");
  l->add_option("--can", live.can, "Controller on this SocketCAN interface (e.g. can0)");
  l->add_option("--serial", live.serial, "Controller on this serial line, DEV[:BAUD]");
  l->add_option("--tscbm", live.tscbm, "Listen for NTCIP 1202 TSCBM SPaT on HOST:PORT");
  l->add_option("--tscbm-mapping", live.tscbm_mapping, "JSON phase-to-signal-group mapping");
  l->add_option("--duration", live.duration_s,
                "Stop after this many seconds (default: until a signal)");
  l->add_flag("--recording-clock", live.recording_clock,
              "With --tracks CSV and --can: the first CAN frame starts the CSV's clock; cycles "
              "on its timestamps, frames at their receive times (equals replay of what arrived)");
  add_common_options(l, &live.common);

  CLI11_PARSE(app, argc, argv);
  if (r->parsed()) return run_replay(replay);
  if (l->parsed()) return run_live(live);
  return 2;
}
