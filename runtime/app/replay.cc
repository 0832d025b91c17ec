// i2x-rsu replay: a recorded scene (a V2X-Seq tracks CSV and the controller's
// candump log) through the same cycle the RSU runs live, in the log's time, at
// the recording's pace or as fast as possible.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "http_view.h"
#include "i2x/io/can_log_time_input.h"
#include "i2x/io/candump.h"
#include "i2x/tracks/tracks_csv.h"
#include "input_counts.h"
#include "service.h"

namespace fs = std::filesystem;

namespace i2x::rsu_app {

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
  if (service.http) {
    service.http->count_inputs = [&](InputTally* t) {
      count_replay_inputs(signals, *can_source, csv, t);
    };
  }
  install_stop_handlers();
  io::SignalSnapshot snapshot;
  const auto wall_start = std::chrono::steady_clock::now();
  for (size_t i = 0; i < cycles && !stop_requested(); ++i) {
    const tracks::TrackFrame& frame = replay.frame(i);
    const auto time_ns = static_cast<int64_t>(std::llround(frame.timestamp_s * 1e9));
    if (o.realtime) {
      std::this_thread::sleep_until(wall_start + std::chrono::milliseconds(board.period_ms) *
                                                     static_cast<int64_t>(i));
    }
    const runtime::CycleResult r =
        service.run_recorded(signals, frame, time_ns, i, cycles, &snapshot);
    // Debug only, outside the cycle: the model's inputs and outputs of this cycle.
    if (!o.dump_inputs.empty() &&
        std::find(o.dump_cycles.begin(), o.dump_cycles.end(), i) != o.dump_cycles.end()) {
      if (!r.used_model || !service.dump_inputs(o.dump_inputs, i)) {
        log_event("dump", "cycle " + std::to_string(i) + " did not run the model: not dumped");
      }
    }
  }

  InputTally counted;
  count_replay_inputs(signals, *can_source, csv, &counted);
  return service.hold_http(service.finish(
      {
          {"mode", "replay"},
          {"tracks_file", tracks_path},
          {"can_log", can_path},
          {"rejected", counted.rejected.json()},
      },
      can_feed_signal_counts(signals.counters())));
}

}  // namespace i2x::rsu_app
