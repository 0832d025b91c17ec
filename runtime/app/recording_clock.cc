// i2x-rsu live --recording-clock: a recorded scene (tracks CSV) against a controller
// replaying its log onto SocketCAN (canplayer). Its first frame starts the
// recording's clock; ticks fall on the CSV's timestamps on that clock and
// frames count at their kernel receive times, so the run is a function of
// what arrived when, and `replay` of the same tracks with the received frames
// (candump -L) gives the same cycles, bit for bit up to the float arithmetic.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <thread>

#include "http_view.h"
#include "i2x/io/can_log_time_input.h"
#include "i2x/io/socketcan_source.h"
#include "i2x/tracks/tracks_csv.h"
#include "input_counts.h"
#include "service.h"

namespace i2x::rsu_app {

namespace {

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

}  // namespace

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

  install_stop_handlers();
  const runtime::BoardProfile& board = service.board;
  std::fprintf(stderr,
               "i2x-rsu live: board %s (N_max %d, MTU %d, deadline %d ms), recording clock: "
               "waiting for the first frame on %s\n",
               board.name.c_str(), board.n_max, board.mtu, board.deadline_ms, o.can.c_str());
  const auto wait_start = std::chrono::steady_clock::now();
  while (!stop_requested() && !source.started()) {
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
  const auto count_inputs = [&](InputTally* t) {
    t->clear();
    count_codec(signals.codec(), &t->rejected);
    for (int e = 0; e < static_cast<int>(io::SocketCanError::kCount); ++e) {
      const auto cause = static_cast<io::SocketCanError>(e);
      t->rejected.add("socketcan_", io::to_string(cause), socketcan->count(cause));
    }
    const io::CanFeedCounters& c = signals.counters();
    count_csv(csv.counters(), &t->rejected);
    t->rejected.add("log_", "time_backwards", c.time_backwards);
    t->rejected.add("log_", "time_jumps", c.time_jumps);
    t->rejected.add("log_", "polls_over_budget", c.polls_over_budget);
    t->signal.add("", "can_frames", c.frames);
    t->signal.add("", "group_updates", c.group_updates);
    t->signal.add("", "heartbeats", c.heartbeats);
    t->feed.add("", "perception_frames", ran);
  };
  if (service.http) service.http->count_inputs = count_inputs;
  auto buffer = std::make_unique<tracks::TrackFrame>();
  for (size_t i = 0; i < cycles && !stop_requested(); ++i) {
    csv.copy_frame(i, buffer.get());
    const tracks::TrackFrame& frame = *buffer;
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
    service.run_recorded(signals, frame, time_ns, i, cycles, &snapshot);
  }

  const double last_late_ms = ran ? static_cast<double>(late[ran - 1]) * 1e-6 : 0.0;
  std::sort(late.begin(), late.begin() + static_cast<std::ptrdiff_t>(ran));

  InputTally counted;
  count_inputs(&counted);
  return service.hold_http(service.finish(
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
          {"rejected", counted.rejected.json()},
      },
      can_feed_signal_counts(signals.counters())));
}

}  // namespace i2x::rsu_app
