// i2x-rsu: the roadside unit's prediction service.
//
//   i2x-rsu replay --recording DIR [--board NAME] [--realtime] [--capture FILE]
//                  [--udp HOST:PORT] [--stats-json FILE]
//
// `replay` runs a recorded scene (a V2X-Seq tracks CSV and the controller's
// candump log) through the same cycle the RSU runs live, at the recording's
// pace or as fast as possible, and prints a summary. Options may also come
// from a TOML file (--config), one key per option under [replay].
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "i2x/io/candump.h"
#include "i2x/io/dbc.h"
#include "i2x/payload/capture.h"
#include "i2x/payload/udp.h"
#include "i2x/runtime/board_profile.h"
#include "i2x/runtime/can_replay_input.h"
#include "i2x/runtime/rsu_cycle.h"
#include "i2x/tracks/tracks_csv.h"

namespace fs = std::filesystem;
using namespace i2x;

namespace {

struct ReplayOptions {
  std::string recording;
  std::string tracks;
  std::string can_log;
  std::string board = "host-x86_64";
  std::string profile;
  std::string dbc;
  std::string capture;
  std::string udp;
  std::string stats_json;
  bool realtime = false;
  bool quiet = false;
  int max_cycles = 0;
  uint32_t rsu_id = 1;
};

// Fans each fragment out to the capture file and the UDP socket, when set.
class FragmentSinks : public runtime::PayloadSink {
 public:
  payload::CaptureWriter capture;
  payload::UdpSocket udp;
  bool use_capture = false;
  bool use_udp = false;
  bool send(std::span<const uint8_t> fragment) override {
    bool ok = true;
    if (use_capture) ok = capture.write(fragment) && ok;
    if (use_udp) ok = udp.send(fragment) && ok;
    return ok;
  }
};

void log_event(const char* what, const std::string& detail) {
  std::fprintf(stderr, "i2x-rsu: %s: %s\n", what, detail.c_str());
}

nlohmann::json latency_json(const runtime::RsuCycle& cycle) {
  nlohmann::json j;
  for (int s = 0; s < static_cast<int>(runtime::CycleStage::kCount); ++s) {
    const auto stage = static_cast<runtime::CycleStage>(s);
    const runtime::LatencySummary l = cycle.latency(stage);
    j[runtime::to_string(stage)] = {{"p50_ms", static_cast<double>(l.p50_ns) * 1e-6},
                                    {"p99_ms", static_cast<double>(l.p99_ns) * 1e-6},
                                    {"max_ms", static_cast<double>(l.max_ns) * 1e-6}};
  }
  return j;
}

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
  if (tracks_path.empty() || can_path.empty()) {
    log_event("error", "give --recording DIR, or both --tracks and --can");
    return 2;
  }

  std::string error;
  runtime::BoardProfile board;
  const std::string profile_path =
      o.profile.empty() ? std::string(I2X_SOURCE_DIR) + "/boards/profiles/" + o.board + ".toml"
                        : o.profile;
  if (!runtime::load_board_profile(profile_path, &board, &error)) {
    log_event("error", error);
    return 2;
  }
  if (board.numeric == runtime::NumericPath::kFixed) {
    log_event("error", board.name + ": the fixed-point path is not built yet; use a float profile");
    return 2;
  }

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
  const std::string dbc_path =
      o.dbc.empty() ? std::string(I2X_SOURCE_DIR) + "/io/signal_controller.dbc" : o.dbc;
  const io::DbcParseResult dbc = io::load_dbc(dbc_path);
  if (!dbc.dbc) {
    log_event("error", dbc_path + ": " + dbc.error);
    return 1;
  }
  auto codec = io::SignalCanCodec::create(*dbc.dbc, &error);
  if (!codec) {
    log_event("error", error);
    return 1;
  }
  runtime::CanReplayInput signals(&*can_source, std::move(*codec));

  FragmentSinks sinks;
  if (!o.capture.empty()) {
    fs::create_directories(fs::absolute(o.capture).parent_path());
    if (!sinks.capture.open(o.capture, &error)) {
      log_event("error", error);
      return 1;
    }
    sinks.use_capture = true;
  }
  if (!o.udp.empty()) {
    const auto colon = o.udp.rfind(':');
    if (colon == std::string::npos ||
        !sinks.udp.open_sender(o.udp.substr(0, colon),
                               static_cast<uint16_t>(std::stoi(o.udp.substr(colon + 1))), &error)) {
      log_event("error", "--udp " + o.udp + ": " + (error.empty() ? "want HOST:PORT" : error));
      return 2;
    }
    sinks.use_udp = true;
  }

  runtime::RsuCycleConfig config;
  config.tracks.capacity = board.n_max;
  config.tracks.history_steps = 50;
  config.encoder.rsu_id = o.rsu_id;
  config.encoder.mtu = static_cast<size_t>(board.mtu);
  config.encoder.max_agents = board.n_max;
  config.deadline_ns = static_cast<int64_t>(board.deadline_ms) * 1'000'000;
  runtime::RsuCycle cycle(config, /*model=*/nullptr, &sinks);

  const size_t frames = replay.frame_count();
  const size_t cycles = o.max_cycles > 0 ? std::min<size_t>(frames, o.max_cycles) : frames;
  std::fprintf(
      stderr, "i2x-rsu replay: %s, %zu cycles, board %s (N_max %d, MTU %d, deadline %d ms)\n",
      tracks_path.c_str(), cycles, board.name.c_str(), board.n_max, board.mtu, board.deadline_ms);
  const bool tty = isatty(STDERR_FILENO);
  bool was_stale = true;
  io::SignalSnapshot snapshot;
  const auto wall_start = std::chrono::steady_clock::now();
  for (size_t i = 0; i < cycles; ++i) {
    const tracks::TrackFrame& frame = replay.frame(i);
    const auto time_ns = static_cast<int64_t>(std::llround(frame.timestamp_s * 1e9));
    if (o.realtime) {
      std::this_thread::sleep_until(wall_start + std::chrono::milliseconds(board.period_ms * i));
    }
    signals.poll_until(time_ns);
    signals.snapshot(time_ns, &snapshot);
    if (snapshot.controller_stale != was_stale) {
      log_event("signal", snapshot.controller_stale ? "controller silent: lights unknown"
                                                    : "controller alive");
      was_stale = snapshot.controller_stale;
    }
    const runtime::CycleResult r =
        cycle.run(frame, snapshot, static_cast<uint64_t>(std::llround(frame.timestamp_s * 1e3)));
    if (!o.quiet && (tty ? i % 10 == 9 : i % 100 == 99)) {
      const auto l = cycle.latency(runtime::CycleStage::kTotal);
      std::fprintf(stderr, "%scycle %zu/%zu  agents %d  fragments %d  %zu B  p50 %.2f ms%s",
                   tty ? "\r" : "", i + 1, cycles, r.agents, r.fragments, r.bytes,
                   static_cast<double>(l.p50_ns) * 1e-6, tty ? "" : "\n");
    }
  }
  if (tty && !o.quiet) std::fprintf(stderr, "\n");

  const runtime::CycleCounters& c = cycle.counters();
  const runtime::TrackTableCounters& t = cycle.tracks().counters();
  nlohmann::json stats = {
      {"tracks_file", tracks_path},
      {"can_log", can_path},
      {"board", board.name},
      {"predictor", cycle.last_predictor()},
      {"cycles", c.cycles},
      {"model_cycles", c.model_cycles},
      {"latency", latency_json(cycle)},
      {"payload",
       {{"fragments", c.fragments},
        {"bytes", c.payload_bytes},
        {"bytes_per_cycle", c.cycles ? static_cast<double>(c.payload_bytes) / c.cycles : 0.0},
        {"max_fragment_bytes", c.max_fragment_bytes},
        {"mtu", board.mtu}}},
      {"agents_predicted", c.agents_predicted},
      {"fallbacks",
       {{"deadline", c.fallback_deadline},
        {"model_failed", c.fallback_failed},
        {"no_model", c.fallback_no_model}}},
      {"drops",
       {{"agents_over_budget", c.agents_dropped_budget},
        {"agents_invalid", c.agents_invalid},
        {"encode_errors", c.encode_errors},
        {"send_failed", c.send_failed},
        {"deadline_overruns", cycle.deadline().counters().overruns},
        {"tracks_rejected_capacity", t.rejected_capacity},
        {"tracks_evicted_for_capacity", t.evicted_for_capacity},
        {"tracks_rejected_duplicate", t.rejected_duplicate},
        {"tracks_rejected_non_finite", t.rejected_non_finite},
        {"csv_bad_rows", csv.bad_rows},
        {"csv_non_finite", csv.non_finite},
        {"csv_duplicate_id", csv.duplicate_id},
        {"csv_unknown_type", csv.unknown_type}}},
      {"signal",
       {{"can_frames", signals.counters().frames},
        {"group_updates", signals.counters().group_updates},
        {"heartbeats", signals.counters().heartbeats}}},
  };
  nlohmann::json can_errors;
  for (int e = 0; e < static_cast<int>(io::CanError::kCount); ++e) {
    const auto cause = static_cast<io::CanError>(e);
    can_errors[io::to_string(cause)] = signals.codec().count(cause);
  }
  for (int e = 0; e < static_cast<int>(io::CandumpError::kCount); ++e) {
    const auto cause = static_cast<io::CandumpError>(e);
    can_errors[std::string("log_") + io::to_string(cause)] = can_source->count(cause);
  }
  stats["signal"]["rejected"] = can_errors;

  std::printf("replay summary: %llu cycles (%s), %llu agent predictions\n",
              static_cast<unsigned long long>(c.cycles), cycle.last_predictor(),
              static_cast<unsigned long long>(c.agents_predicted));
  for (int s = 0; s < static_cast<int>(runtime::CycleStage::kCount); ++s) {
    const auto stage = static_cast<runtime::CycleStage>(s);
    const auto l = cycle.latency(stage);
    std::printf("  %-8s p50 %8.3f ms  p99 %8.3f ms  max %8.3f ms\n", runtime::to_string(stage),
                static_cast<double>(l.p50_ns) * 1e-6, static_cast<double>(l.p99_ns) * 1e-6,
                static_cast<double>(l.max_ns) * 1e-6);
  }
  std::printf("  payload  %llu fragments, %llu bytes (%.0f B/cycle), largest %llu B of MTU %d\n",
              static_cast<unsigned long long>(c.fragments),
              static_cast<unsigned long long>(c.payload_bytes),
              stats["payload"]["bytes_per_cycle"].get<double>(),
              static_cast<unsigned long long>(c.max_fragment_bytes), board.mtu);
  std::printf("  signal   %llu CAN frames, %llu group updates, %llu heartbeats\n",
              static_cast<unsigned long long>(signals.counters().frames),
              static_cast<unsigned long long>(signals.counters().group_updates),
              static_cast<unsigned long long>(signals.counters().heartbeats));
  std::printf("  fallback %llu cycles to constant velocity (deadline %llu, model failed %llu, no model %llu)\n",
              static_cast<unsigned long long>(c.fallback_deadline + c.fallback_failed + c.fallback_no_model),
              static_cast<unsigned long long>(c.fallback_deadline),
              static_cast<unsigned long long>(c.fallback_failed),
              static_cast<unsigned long long>(c.fallback_no_model));
  std::printf("  drops   ");
  int shown = 0;
  for (const auto& [cause, n] : stats["drops"].items()) {
    if (n.get<uint64_t>() > 0) std::printf(" %s=%llu", cause.c_str(), n.get<unsigned long long>());
    shown += n.get<uint64_t>() > 0;
  }
  for (const auto& [cause, n] : can_errors.items()) {
    if (n.get<uint64_t>() > 0)
      std::printf(" can_%s=%llu", cause.c_str(), n.get<unsigned long long>());
    shown += n.get<uint64_t>() > 0;
  }
  std::printf("%s\n", shown ? "" : " none");

  if (!o.stats_json.empty()) {
    fs::create_directories(fs::absolute(o.stats_json).parent_path());
    std::ofstream(o.stats_json) << stats.dump(2) << "\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"i2x-rsu: infrastructure-side joint trajectory prediction for V2X"};
  app.set_config("--config", "", "TOML file with option values ([replay] section)");
  app.require_subcommand(1);

  ReplayOptions replay;
  CLI::App* r = app.add_subcommand("replay", "Run a recorded scene (tracks CSV + candump log)");
  r->add_option("--recording", replay.recording,
                "Recording folder (tracks_observed.csv or tracks.csv, can.log)");
  r->add_option("--tracks", replay.tracks, "V2X-Seq tracks CSV (overrides the recording's)");
  r->add_option("--can", replay.can_log, "Controller candump log (overrides the recording's)");
  r->add_option("--board", replay.board, "Board profile name (boards/profiles/NAME.toml)");
  r->add_option("--profile", replay.profile, "Board profile file (instead of --board)");
  r->add_option("--dbc", replay.dbc, "DBC of the controller frames");
  r->add_option("--capture", replay.capture, "Write every payload fragment to this capture file");
  r->add_option("--udp", replay.udp, "Send every payload fragment to HOST:PORT");
  r->add_option("--stats-json", replay.stats_json, "Write the run's statistics as JSON");
  r->add_option("--max-cycles", replay.max_cycles, "Stop after this many cycles");
  r->add_option("--rsu-id", replay.rsu_id, "RSU id in every payload");
  r->add_flag("--realtime", replay.realtime,
              "Pace cycles at the board's period (default: as fast as possible)");
  r->add_flag("--quiet", replay.quiet, "No progress line");

  CLI11_PARSE(app, argc, argv);
  if (r->parsed()) return run_replay(replay);
  return 2;
}
