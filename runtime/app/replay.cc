// i2x-rsu replay: a recorded scene (a V2X-Seq tracks CSV and the controller's
// candump log) through the same cycle the RSU runs live, in the log's time, at
// the recording's pace or as fast as possible.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <thread>

#include "http_view.h"
#include "i2x/io/can_log_time_input.h"
#include "i2x/io/candump.h"
#include "i2x/tracks/tracks_csv.h"
#include "input_counts.h"
#include "process_memory.h"
#include "service.h"

namespace fs = std::filesystem;

namespace i2x::rsu_app {

namespace {

// Latency quantiles and counters per minute of recorded time, as JSON lines
// (--minute-stats). Storage is sized once; a minute's close sorts in place.
class MinuteStats {
 public:
  MinuteStats(const std::string& path, const runtime::RsuCycle& cycle)
      : out_(path.empty() ? nullptr : std::fopen(path.c_str(), "w")), cycle_(cycle) {
    samples_.reserve(kMaxSamples);
  }
  ~MinuteStats() {
    if (out_) std::fclose(out_);
  }
  MinuteStats(const MinuteStats&) = delete;
  MinuteStats& operator=(const MinuteStats&) = delete;
  bool failed_to_open(const std::string& path) const { return !path.empty() && !out_; }

  // One cycle of recorded time `time_s` that took `ns` of wall time.
  void add(double time_s, int64_t ns) {
    if (!out_) return;
    const auto minute = static_cast<int64_t>(std::floor(time_s / 60.0));
    if (minute != minute_ && !samples_.empty()) close();
    minute_ = minute;
    if (samples_.size() < kMaxSamples) samples_.push_back(ns);
  }
  void close() {
    if (!out_ || samples_.empty()) return;
    std::sort(samples_.begin(), samples_.end());
    const auto rank = [&](double q) {
      const auto k = static_cast<size_t>(std::ceil(q * static_cast<double>(samples_.size())));
      return static_cast<double>(samples_[std::max<size_t>(k, 1) - 1]) * 1e-6;
    };
    const runtime::CycleCounters& c = cycle_.counters();
    std::fprintf(out_,
                 "{\"minute\": %lld, \"cycles\": %zu, \"p50_ms\": %.4f, \"p99_ms\": %.4f, "
                 "\"max_ms\": %.4f, \"rss_kb\": %ld, \"total_cycles\": %llu, "
                 "\"model_cycles\": %llu, \"fragments\": %llu, \"encode_errors\": %llu, "
                 "\"send_failed\": %llu, \"deadline_fallbacks\": %llu}\n",
                 static_cast<long long>(minute_), samples_.size(), rank(0.5), rank(0.99),
                 static_cast<double>(samples_.back()) * 1e-6, read_process_memory().rss_kb,
                 static_cast<unsigned long long>(c.cycles),
                 static_cast<unsigned long long>(c.model_cycles),
                 static_cast<unsigned long long>(c.fragments),
                 static_cast<unsigned long long>(c.encode_errors),
                 static_cast<unsigned long long>(c.send_failed),
                 static_cast<unsigned long long>(c.fallback_deadline));
    std::fflush(out_);
    samples_.clear();
  }

 private:
  static constexpr size_t kMaxSamples = 4096;  // 60 s at 10 Hz is 600
  std::FILE* out_;
  const runtime::RsuCycle& cycle_;
  std::vector<int64_t> samples_;
  int64_t minute_ = 0;
};

// Frame i of pass `pass` (the recorded frame, copied into `frame`): recorded
// time and track ids moved on by whole passes, so a loop of the recording is
// one long scene to the cycle.
void shift_frame(int pass, double span_s, uint32_t id_span, tracks::TrackFrame* frame) {
  frame->timestamp_s += span_s * pass;
  for (int t = 0; t < frame->num_tracks; ++t)
    frame->tracks[static_cast<size_t>(t)].id += id_span * static_cast<uint32_t>(pass);
}

}  // namespace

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
  if (const uint64_t dropped =
          csv.bad_rows + csv.non_finite + csv.duplicate_id + csv.too_many + csv.bad_timestamp;
      dropped > 0) {
    log_event("tracks", std::to_string(dropped) + " rows dropped while loading " + tracks_path);
  }
  std::unique_ptr<io::CandumpReplaySource> can_source;
  std::unique_ptr<io::CanLogTimeInput> signals;
  // The controller log's counts of the passes before the current one; the
  // summary and /metrics add the current pass's to them (input_counts.h).
  InputTally finished_passes;
  io::CanFeedCounters feed_total;
  const auto collect = [&]() {
    if (!signals) return;
    InputTally pass;
    count_can_log(*signals, *can_source, &pass);
    finished_passes.rejected.add_from(pass.rejected);
    finished_passes.signal.add_from(pass.signal);
    const io::CanFeedCounters& c = signals->counters();
    feed_total.frames += c.frames;
    feed_total.group_updates += c.group_updates;
    feed_total.heartbeats += c.heartbeats;
  };
  // Everything counted so far: finished passes, the current one, the CSV.
  const auto count_inputs = [&](InputTally* t) {
    t->clear();
    if (signals) count_can_log(*signals, *can_source, t);
    t->rejected.add_from(finished_passes.rejected);
    t->signal.add_from(finished_passes.signal);
    count_csv(csv, &t->rejected);
  };
  // Each pass reads the controller's log from its start (start-up work, outside the cycle).
  const auto open_signals = [&]() {
    // The last pass's log goes first, so a soak's passes reuse its memory.
    collect();
    signals.reset();
    can_source.reset();
    auto source =
        io::CandumpReplaySource::open(can_path, io::ReplayPacing::kAsFastAsPossible, &error);
    if (!source) return false;
    auto codec = load_codec(o.common.dbc, &error);
    if (!codec) return false;
    can_source = std::make_unique<io::CandumpReplaySource>(std::move(*source));
    signals = std::make_unique<io::CanLogTimeInput>(can_source.get(), std::move(*codec));
    return true;
  };
  if (!open_signals()) {
    log_event("error", error);
    return 1;
  }

  const size_t frames = replay.frame_count();
  const size_t cycles =
      o.max_cycles > 0 ? std::min<size_t>(frames, static_cast<size_t>(o.max_cycles)) : frames;
  const auto passes = static_cast<size_t>(std::max(o.loop, 1));
  const runtime::BoardProfile& board = service.board;
  std::fprintf(stderr,
               "i2x-rsu replay: %s, %zu cycles, board %s (N_max %d, MTU %d, deadline %d ms)\n",
               tracks_path.c_str(), cycles * passes, board.name.c_str(), board.n_max, board.mtu,
               board.deadline_ms);
  // A pass spans the recording plus one period; ids move past the largest.
  const double span_s =
      frames ? replay.frame(frames - 1).timestamp_s - replay.frame(0).timestamp_s + 0.1 : 0.0;
  uint32_t max_id = 0;
  for (size_t i = 0; i < frames; ++i) {
    for (const tracks::Track& t : replay.frame(i).tracks) max_id = std::max(max_id, t.id);
  }
  const uint32_t id_span = max_id + 1;
  MinuteStats minutes(o.minute_stats, *service.cycle);
  if (minutes.failed_to_open(o.minute_stats)) {
    log_event("error", "--minute-stats " + o.minute_stats + ": cannot write");
    return 1;
  }
  // The cycle's frame: the recorded one copied in (start-up memory, no allocation per cycle).
  auto frame_buffer = std::make_unique<tracks::TrackFrame>();
  if (service.http) service.http->count_inputs = count_inputs;
  install_stop_handlers();
  io::SignalSnapshot snapshot;
  const auto wall_start = std::chrono::steady_clock::now();
  for (size_t pass = 0; pass < passes && !stop_requested(); ++pass) {
    if (pass > 0 && !open_signals()) {
      log_event("error", error);
      return 1;
    }
    for (size_t i = 0; i < cycles && !stop_requested(); ++i) {
      const size_t n = pass * cycles + i;
      replay.copy_frame(i, frame_buffer.get());
      // The controller's log runs in its own time, every pass.
      const auto time_ns = static_cast<int64_t>(std::llround(frame_buffer->timestamp_s * 1e9));
      if (pass > 0) shift_frame(static_cast<int>(pass), span_s, id_span, frame_buffer.get());
      const tracks::TrackFrame& frame = *frame_buffer;
      if (o.realtime) {
        std::this_thread::sleep_until(wall_start + std::chrono::milliseconds(board.period_ms) *
                                                       static_cast<int64_t>(n));
      }
      const auto t0 = std::chrono::steady_clock::now();
      const runtime::CycleResult r =
          service.run_recorded(*signals, frame, time_ns, n, cycles * passes, &snapshot);
      minutes.add(frame.timestamp_s - replay.frame(0).timestamp_s,
                  std::chrono::duration_cast<std::chrono::nanoseconds>(
                      std::chrono::steady_clock::now() - t0)
                      .count());
      // Debug only, outside the cycle: the model's inputs and outputs of this cycle.
      if (!o.dump_inputs.empty() &&
          std::find(o.dump_cycles.begin(), o.dump_cycles.end(), n) != o.dump_cycles.end()) {
        if (!r.used_model || !service.dump_inputs(o.dump_inputs, n)) {
          log_event("dump", "cycle " + std::to_string(n) + " did not run the model: not dumped");
        }
      }
    }
  }
  minutes.close();

  collect();
  signals.reset();  // its counts are in finished_passes now
  InputTally counted;
  count_inputs(&counted);
  return service.hold_http(service.finish(
      {
          {"mode", "replay"},
          {"tracks_file", tracks_path},
          {"can_log", can_path},
          {"passes", passes},
          {"rejected", counted.rejected.json()},
      },
      can_feed_signal_counts(feed_total)));
}

}  // namespace i2x::rsu_app
