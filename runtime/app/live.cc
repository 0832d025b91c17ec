// i2x-rsu live: ticks at the board's period on the monotonic clock, taking the
// newest perception frame and the signal controller's state at each tick.
// `--recording-clock` is recording_clock.cc.
#include <poll.h>

#include <array>
#include <chrono>
#include <filesystem>
#include <thread>

#include "http_view.h"
#include "i2x/io/signal_inputs.h"
#include "i2x/io/socketcan_source.h"
#include "i2x/tracks/track_feed.h"
#include "i2x/tracks/tracks_csv.h"
#include "input_counts.h"
#include "service.h"
#include "systemd_notify.h"

namespace i2x::rsu_app {

namespace {

// Until the next tick the cycle thread sleeps in poll(2) on the socket inputs
// (SocketCAN, TSCBM, the track feed) and drains them as soon as one has data:
// a burst beyond a kernel receive buffer within one period is read, not
// dropped, and a quiet input costs no wake-up (polling every millisecond
// cost a thousand a second, each preempting whatever shared the core).
// Drains are at least kMinDrainGap apart, so a flood holds the thread no more
// than that polling did.
class InputWait {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr auto kMinDrainGap = std::chrono::milliseconds(1);

  void add(int fd) {
    if (fd >= 0 && count_ < fds_.size())
      fds_[count_++] = {.fd = fd, .events = POLLIN, .revents = 0};
  }
  // Returns at `tick`, or early once a stop is requested.
  template <class Drain>
  void wait_until(Clock::time_point tick, Drain&& drain) {
    auto next_drain = Clock::now();
    while (!stop_requested()) {
      const auto now = Clock::now();
      if (now >= tick) return;
      if (count_ == 0 || now < next_drain) {
        std::this_thread::sleep_until(count_ == 0 ? tick : std::min(next_drain, tick));
        continue;
      }
      const auto left = std::chrono::duration_cast<std::chrono::nanoseconds>(tick - now).count();
      // (time_t and long are 32-bit on armv7)
      const timespec timeout{.tv_sec = static_cast<time_t>(left / 1'000'000'000),
                             .tv_nsec = static_cast<long>(left % 1'000'000'000)};
      // EINTR (a stop signal) and errors end the wait like a timeout: the
      // tick's own poll of each input counts what failed.
      if (::ppoll(fds_.data(), count_, &timeout, nullptr) > 0) {
        drain();
        next_drain = Clock::now() + kMinDrainGap;
      }
    }
  }

 private:
  std::array<pollfd, 3> fds_{};
  nfds_t count_ = 0;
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
  uint64_t items = 0, groups = 0, failures = 0, polls_over_budget = 0;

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
    polls_over_budget += r.over_budget ? 1 : 0;
  }

  // Between ticks: the socket inputs read while the cycle waits, so a burst
  // beyond the kernel's receive buffer within one period is read, not dropped.
  // The serial line is left to the tick (its reconnect is not for every
  // millisecond); a failed read is counted by the tick's poll.
  void drain(int64_t now_ns) {
    if (can) add(can->poll(now_ns));
    if (tscbm) add(tscbm->poll(now_ns));
  }
  void add(const io::PollResult& r) {
    items += static_cast<uint64_t>(r.items);
    groups += static_cast<uint64_t>(r.groups);
    polls_over_budget += r.over_budget ? 1 : 0;
  }

  // Rejected per cause and accepted, as the summary and /metrics show them.
  void count(InputTally* t) const {
    if (codec) count_codec(*codec, &t->rejected);
    if (socketcan) {
      for (int e = 0; e < static_cast<int>(io::SocketCanError::kCount); ++e) {
        const auto cause = static_cast<io::SocketCanError>(e);
        t->rejected.add("socketcan_", io::to_string(cause), socketcan->count(cause));
      }
    }
    if (tscbm_decoder) {
      for (int e = 0; e < static_cast<int>(io::TscbmError::kCount); ++e) {
        const auto cause = static_cast<io::TscbmError>(e);
        t->rejected.add("tscbm_", io::to_string(cause), tscbm_decoder->count(cause));
      }
      count_udp("tscbm_socket_", tscbm_socket.counters(), &t->rejected);
    }
    t->rejected.add("signal_", "polls_over_budget", polls_over_budget);
    t->signal.add("", "items", items);
    t->signal.add("", "group_updates", groups);
    t->signal.add("", "failures", failures);
  }
};

// DEV[:BAUD]. A device path may hold colons itself (/dev/serial/by-path/...):
// a suffix that is no number is part of the path only when that path exists.
bool split_serial(const std::string& text, io::SerialPortConfig* config, std::string* error) {
  config->path = text;
  const auto colon = text.rfind(':');
  if (colon == std::string::npos) return true;
  const std::string baud = text.substr(colon + 1);
  const bool digits = !baud.empty() && baud.size() <= 9 &&
                      baud.find_first_not_of("0123456789") == std::string::npos;
  if (digits) {
    config->path = text.substr(0, colon);
    config->baud = std::stoi(baud);
    return true;
  }
  if (std::filesystem::exists(text)) return true;
  *error = "--serial " + text + ": BAUD '" + baud + "' is not a number (want DEV[:BAUD])";
  return false;
}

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
    if (!split_serial(o.serial, &s->serial_config, error)) return false;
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

}  // namespace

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
  std::unique_ptr<tracks::TrackFeedReceiver> feed;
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
    feed = std::make_unique<tracks::TrackFeedReceiver>(feed_socket);
  } else if (!csv.load(o.tracks_csv, &error)) {
    log_event("error", error);
    return 1;
  }
  const tracks::TrackFrame empty_frame{};

  install_stop_handlers();
  const runtime::BoardProfile& board = service.board;
  std::fprintf(stderr, "i2x-rsu live: board %s (N_max %d, MTU %d, period %d ms, deadline %d ms)\n",
               board.name.c_str(), board.n_max, board.mtu, board.period_ms, board.deadline_ms);
  const auto period = std::chrono::milliseconds(board.period_ms);
  const auto start = std::chrono::steady_clock::now();
  io::SignalSnapshot snapshot;
  uint64_t frames_in = 0, ticks_without_frame = 0;
  const auto count_inputs = [&](InputTally* t) {
    t->clear();
    signals.count(t);
    uint64_t feed_accepted = 0;
    if (feed) {
      const tracks::FeedCounters& fc = feed->decoder().counters();
      for (int s = 1; s < tracks::kFeedStatusCount; ++s) {
        t->rejected.add("feed_", tracks::feed_status_name(static_cast<tracks::FeedStatus>(s)),
                        fc.frames[static_cast<size_t>(s)]);
      }
      t->rejected.add("feed_", "tracks_non_finite", fc.tracks_non_finite);
      t->rejected.add("feed_", "tracks_duplicate_id", fc.tracks_duplicate_id);
      t->rejected.add("feed_", "tracks_too_many", fc.tracks_too_many);
      t->rejected.add("feed_", "polls_over_budget", feed->polls_over_budget());
      count_udp("feed_socket_", feed_socket.counters(), &t->rejected);
      feed_accepted = fc.frames[static_cast<size_t>(tracks::FeedStatus::kAccepted)];
    } else {
      count_csv(csv.counters(), &t->rejected);
    }
    t->feed.add("", "perception_frames", frames_in);
    t->feed.add("", "ticks_without_frame", ticks_without_frame);
    t->feed.add("", "feed_frames_accepted", feed_accepted);
  };
  if (service.http) service.http->count_inputs = count_inputs;
  // The newest perception frame of this period: read while waiting for the tick
  // (TrackFeedReceiver keeps it valid until a newer one is accepted).
  const tracks::TrackFrame* newest = nullptr;
  InputWait inputs;
  if (signals.socketcan) inputs.add(signals.socketcan->fd());
  if (signals.tscbm) inputs.add(signals.tscbm_socket.fd());
  if (feed) inputs.add(feed_socket.fd());
  const auto drain = [&] {
    signals.drain(monotonic_ns());
    if (feed) {
      if (const tracks::TrackFrame* f = feed->poll()) newest = f;
    }
  };
  SystemdNotifier systemd;  // Type=notify: ready now, a watchdog ping per completed cycle
  systemd.ready();
  for (size_t i = 0; !stop_requested(); ++i) {
    const auto tick = start + period * static_cast<int64_t>(i);
    if (o.duration_s > 0 && tick - start > std::chrono::duration<double>(o.duration_s)) break;
    inputs.wait_until(tick, drain);
    if (stop_requested()) break;
    const int64_t now_ns = monotonic_ns();
    signals.poll(now_ns);
    signals.tracker.snapshot(now_ns, &snapshot);
    service.note_signal(snapshot);

    const tracks::TrackFrame* current = &empty_frame;
    if (feed) {
      // Every datagram waiting (within a time budget); the newest accepted wins.
      if (const tracks::TrackFrame* f = feed->poll()) newest = f;
      if (newest) current = newest;
      newest = nullptr;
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
    service.publish(r, snapshot);
    service.progress(i, 0, r);
    systemd.watchdog();
  }
  systemd.stopping();

  InputTally counted;
  count_inputs(&counted);
  return service.hold_http(service.finish(
      {
          {"mode", "live"},
          {"tracks", o.tracks_udp.empty() ? o.tracks_csv : "udp " + o.tracks_udp},
          {"perception_frames", frames_in},
          {"ticks_without_frame", ticks_without_frame},
          {"feed_frames_accepted", counted.feed.items()[2].n},
          {"rejected", counted.rejected.json()},
      },
      {{"items", "controller messages", signals.items},
       {"group_updates", "group updates", signals.groups},
       {"failures", "input failures", signals.failures}}));
}

}  // namespace i2x::rsu_app
