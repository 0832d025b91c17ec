// i2x-rsu --http: what the HTTP endpoint shows, and how it gets there
// without the cycle ever waiting on it.
//
// Once per cycle the cycle thread fills a ViewFrame (the counters, the
// stage latencies, the last cycle's tracks with a short history, signal
// heads and predicted modes) in place and publishes it through a triple
// buffer: the writer never waits and never allocates (every frame is sized
// at start-up), the reader always gets the newest whole frame. The server
// thread (http_endpoint.cc) renders /metrics, /healthz, /snapshot from its
// own frame; /map and the page (web/index.html) are made once at start-up.
// Internal to i2x-rsu.
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "i2x/io/signal_snapshot.h"
#include "i2x/payload/prediction_encoder.h"
#include "i2x/runtime/deadline_monitor.h"
#include "i2x/runtime/model_predictor.h"
#include "i2x/runtime/rsu_cycle.h"
#include "i2x/runtime/signal_heads.h"
#include "i2x/runtime/track_table.h"
#include "input_counts.h"

namespace i2x::rsu_app {

struct RadioCounters;
class HttpEndpoint;

inline constexpr size_t kStages = static_cast<size_t>(runtime::CycleStage::kCount);
inline constexpr int kViewHistorySteps = 10;  // the "short history" of each track

// Cumulative stage latency in fixed buckets (Prometheus histogram).
struct StageHistogram {
  // Upper bounds, nanoseconds; +Inf is implicit (the count).
  static constexpr std::array<int64_t, 12> kBoundsNs = {
      50'000,    100'000,    250'000,    500'000,    1'000'000,   2'500'000,
      5'000'000, 10'000'000, 25'000'000, 50'000'000, 100'000'000, 250'000'000};
  std::array<uint64_t, kBoundsNs.size()> buckets{};  // cumulative: samples <= bound
  uint64_t count = 0;
  int64_t sum_ns = 0;
  int64_t max_ns = 0;
  void record(int64_t ns);
};

// The counters of one cycle's end, as the end-of-run summary has them.
struct ViewCounters {
  runtime::CycleCounters cycle;
  runtime::TrackTableCounters tracks;
  runtime::DeadlineCounters deadline;
  uint64_t radio_sent = 0, radio_refused = 0, radio_send_failed = 0;
  bool has_model = false;
  runtime::ModelPredictorCounters model;
  runtime::SignalHeadCounters heads;
  std::array<StageHistogram, kStages> latency{};
  InputTally inputs;
  // What publishing costs the cycle thread (outside the cycle's own stages),
  // as of the previous cycle's publish.
  int64_t publish_last_ns = 0, publish_max_ns = 0;
};

struct AgentView {
  uint32_t id = 0;
  uint8_t type = 0;
  float x = 0, y = 0, heading = 0, speed = 0;
  int history = 0;  // valid points in the frame's history row, oldest first
  std::array<float, payload::kMaxModes> probability{};
};

struct HeadView {
  uint8_t color = 0;          // io::SignalColor
  float remaining_s = -1.0f;  // of the colour now; negative: unknown
};

// Sizes of a ViewFrame, fixed at start-up.
struct ViewLimits {
  int agents = 0;
  int modes = 0;
  int future_steps = 0;
  int heads = 0;
};

struct ViewFrame {
  explicit ViewFrame(const ViewLimits& limits);

  bool any = false;          // a cycle has been published
  uint64_t cycle = 0;        // the payload's cycle number
  uint64_t time_ms = 0;      // the payload's time
  int64_t published_ns = 0;  // steady clock, when the cycle thread published it
  bool used_model = false;
  const char* predictor = "";
  int modes = 0, future_steps = 0, agents = 0;
  std::array<int64_t, kStages> stage_ns{};
  std::array<float, payload::kMaxModes> scene_probability{};
  bool controller_stale = true;
  int64_t controller_age_ns = -1;
  ViewLimits limits;
  std::vector<AgentView> agent;         // [limits.agents]
  std::vector<payload::Point> history;  // [limits.agents][kViewHistorySteps]
  std::vector<payload::Point> points;   // [limits.agents][limits.modes][limits.future_steps]
  std::vector<HeadView> heads;          // [limits.heads], in the head table's order
  ViewCounters counters;

  payload::Point* history_row(int a) {
    return &history[static_cast<size_t>(a) * kViewHistorySteps];
  }
  payload::Point* mode_row(int a, int k) {
    return &points[(static_cast<size_t>(a) * static_cast<size_t>(limits.modes) +
                    static_cast<size_t>(k)) *
                   static_cast<size_t>(limits.future_steps)];
  }
  const payload::Point* history_row(int a) const {
    return &history[static_cast<size_t>(a) * kViewHistorySteps];
  }
  const payload::Point* mode_row(int a, int k) const {
    return &points[(static_cast<size_t>(a) * static_cast<size_t>(limits.modes) +
                    static_cast<size_t>(k)) *
                   static_cast<size_t>(limits.future_steps)];
  }
};

// One writer, one reader, newest value wins; neither ever waits.
class TripleBuffer {
 public:
  explicit TripleBuffer(const ViewLimits& limits);
  ViewFrame& back() { return *frames_[back_]; }
  // Makes back() the newest frame; the writer gets another one to fill.
  void publish();
  // The newest frame published (the reader's own until its next call).
  const ViewFrame& read();

 private:
  static constexpr unsigned kFresh = 4;
  std::array<std::unique_ptr<ViewFrame>, 3> frames_;
  unsigned back_ = 0, front_ = 1;
  std::atomic<unsigned> middle_{2};
};

// What the endpoint knows of the site, fixed at start-up.
struct ViewStatic {
  int period_ms = 100;
  int deadline_ms = 100;
  std::string board;
  std::vector<int> model_sizes;  // N_max of each generated variant, runs_per_n_max's labels
  std::string numeric;           // the model's numeric path, "float" or "fixed" (empty: no model)
  std::string map_json;          // /map: lanes and signal heads
  std::vector<int> head_groups;  // signal group of each head
};

// The endpoint's renderings of a frame (server thread; they allocate).
std::string render_metrics(const ViewFrame& f, const ViewStatic& site);
std::string render_snapshot(const ViewFrame& f, const ViewStatic& site);
// 200 with "ok ..." or 503 with the reasons, one a line.
struct Health {
  int status = 200;
  std::string body;
};
Health check_health(const ViewFrame& f, const ViewStatic& site, int64_t now_ns, bool finished);

// The map's lanes and the signal heads as /map's JSON.
std::string map_view_json(const runtime::SceneMap& map, const runtime::SignalHeadTable& heads);

// The endpoint: publishing (cycle thread) and serving (its own threads).
class HttpView {
 public:
  HttpView(const ViewLimits& limits, ViewStatic site);
  ~HttpView();
  // Binds HOST:PORT (port 0: any free one, logged) and starts serving.
  bool start(const std::string& host, uint16_t port, std::string* error);
  uint16_t port() const { return port_; }

  // The mode's input counts, called on the cycle thread once per cycle;
  // set once the mode's inputs are open. Must not allocate.
  std::function<void(InputTally*)> count_inputs;
  // Cycle thread: fill back(), then publish().
  ViewFrame& back() { return buffer_.back(); }
  void publish() { buffer_.publish(); }
  void record_latency(const runtime::CycleResult& r);
  void record_publish(int64_t ns) {
    publish_last_ns_ = ns;
    publish_max_ns_ = std::max(publish_max_ns_, ns);
  }
  int64_t publish_last_ns() const { return publish_last_ns_; }
  int64_t publish_max_ns() const { return publish_max_ns_; }
  const std::array<StageHistogram, kStages>& latency() const { return latency_; }
  // The run has ended and its summary is written: /healthz says so.
  void mark_finished() { finished_.store(true, std::memory_order_release); }

  // Server threads: the newest frame, under the readers' own lock.
  template <class F>
  auto with_frame(F&& f) {
    std::lock_guard<std::mutex> lock(read_mutex_);
    return f(buffer_.read());
  }
  // Server threads: /snapshot of the newest frame, rendered once per
  // published frame however many clients ask for it (the page and a second
  // client each ask every cycle).
  std::string snapshot();
  // The same for a stream: false (nothing written) while the newest frame is
  // the one published at *published_ns; else its text and its time.
  bool snapshot_after(int64_t* published_ns, std::string* out);
  const ViewStatic& site() const { return site_; }
  bool finished() const { return finished_.load(std::memory_order_acquire); }

 private:
  void render_newest();  // under read_mutex_

  TripleBuffer buffer_;
  ViewStatic site_;
  std::array<StageHistogram, kStages> latency_{};
  int64_t publish_last_ns_ = 0, publish_max_ns_ = 0;
  std::mutex read_mutex_;  // readers only: the cycle never takes it
  std::string snapshot_;   // of the frame published at snapshot_ns_ (under read_mutex_)
  int64_t snapshot_ns_ = -1;
  std::atomic<bool> finished_{false};
  std::unique_ptr<HttpEndpoint> endpoint_;
  uint16_t port_ = 0;
};

}  // namespace i2x::rsu_app
