// i2x-rsu --http: the frame, its triple buffer and its renderings (http_view.h).
#include "http_view.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "http_endpoint.h"
#include "json_text.h"

namespace i2x::rsu_app {

namespace {

// Millimetres are plenty for a picture and keep the JSON short.
double mm(float v) { return std::round(static_cast<double>(v) * 1000.0) / 1000.0; }

// The Prometheus text exposition format, one family at a time.
class Exposition {
 public:
  void family(const char* name, const char* type, const char* help) {
    text_ += "# HELP ";
    text_ += name;
    text_ += ' ';
    text_ += help;
    text_ += "\n# TYPE ";
    text_ += name;
    text_ += ' ';
    text_ += type;
    text_ += '\n';
  }
  void sample(const std::string& name, uint64_t value, const std::string& labels = "") {
    line(name, labels);
    text_ += std::to_string(value);
    text_ += '\n';
  }
  void sample_double(const std::string& name, double value, const std::string& labels = "") {
    line(name, labels);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", value);
    text_ += buf;
    text_ += '\n';
  }
  // family + one unlabelled sample
  void counter(const char* name, const char* help, uint64_t value) {
    family(name, "counter", help);
    sample(name, value);
  }
  void gauge(const char* name, const char* help, double value) {
    family(name, "gauge", help);
    sample_double(name, value);
  }
  std::string take() { return std::move(text_); }

 private:
  void line(const std::string& name, const std::string& labels) {
    text_ += name;
    if (!labels.empty()) {
      text_ += '{';
      text_ += labels;
      text_ += '}';
    }
    text_ += ' ';
  }
  std::string text_;
};

std::string label(const char* key, const std::string& value) {
  return std::string(key) + "=\"" + value + "\"";
}

void input_family(Exposition* e, const char* name, const char* help, const char* key,
                  const InputCounts& counts) {
  if (counts.items().empty()) return;
  e->family(name, "counter", help);
  for (const InputCount& c : counts.items()) e->sample(name, c.n, label(key, c.key()));
}

void latency_families(Exposition* e, const ViewFrame& f) {
  const char* hist = "i2x_cycle_stage_seconds";
  e->family(hist, "histogram", "Time each stage of the cycle took");
  for (size_t s = 0; s < kStages; ++s) {
    const StageHistogram& h = f.counters.latency[s];
    const std::string stage =
        label("stage", runtime::to_string(static_cast<runtime::CycleStage>(s)));
    for (size_t b = 0; b < StageHistogram::kBoundsNs.size(); ++b) {
      char le[32];
      std::snprintf(le, sizeof le, "%g", static_cast<double>(StageHistogram::kBoundsNs[b]) * 1e-9);
      e->sample(std::string(hist) + "_bucket", h.buckets[b], stage + "," + label("le", le));
    }
    e->sample(std::string(hist) + "_bucket", h.count, stage + "," + label("le", "+Inf"));
    e->sample_double(std::string(hist) + "_sum", static_cast<double>(h.sum_ns) * 1e-9, stage);
    e->sample(std::string(hist) + "_count", h.count, stage);
  }
  e->family("i2x_cycle_stage_max_seconds", "gauge", "Slowest run of each stage so far");
  for (size_t s = 0; s < kStages; ++s) {
    e->sample_double("i2x_cycle_stage_max_seconds",
                     static_cast<double>(f.counters.latency[s].max_ns) * 1e-9,
                     label("stage", runtime::to_string(static_cast<runtime::CycleStage>(s))));
  }
}

void model_families(Exposition* e, const ViewFrame& f, const ViewStatic& site) {
  const ViewCounters& c = f.counters;
  if (!c.has_model) return;
  e->family("i2x_model_info", "gauge", "The model that runs: its numeric path (float or fixed)");
  e->sample("i2x_model_info", 1, label("numeric", site.numeric));
  e->family("i2x_model_runs_total", "counter", "Model runs, by the generated size that ran");
  for (size_t v = 0; v < site.model_sizes.size() && v < c.model.runs_per_variant.size(); ++v) {
    e->sample("i2x_model_runs_total", c.model.runs_per_variant[v],
              label("n_max", std::to_string(site.model_sizes[v])));
  }
  e->counter("i2x_model_declined_no_agents_total", "Cycles the model declined: no agent present",
             c.model.declined_no_agents);
  e->counter("i2x_model_agents_cut_total", "Agents beyond the largest generated size",
             c.model.agents_cut);
  e->counter("i2x_model_agents_coasting_total", "Agents predicted while not seen this cycle",
             c.model.agents_coasting);
  e->counter("i2x_model_index_errors_total", "Bounds checks the generated code failed",
             c.model.index_errors);
  e->counter("i2x_model_saturated_inputs_total",
             "Fixed point: input values saturated at the model's boundary (NaN, inf, beyond "
             "the calibrated range)",
             c.model.saturated_inputs);
  e->counter("i2x_model_saturated_map_inputs_total",
             "Fixed point: map values saturated at the model's boundary in init()",
             c.model.saturated_map_inputs);
  e->counter("i2x_model_head_cycles_unknown_total",
             "Signal head-cycles masked (stale, unknown colour or no group)",
             c.heads.heads_unknown);
  e->counter("i2x_model_head_cycles_next_duration_unknown_total",
             "Signal head-cycles whose next colour's duration was unknown",
             c.heads.next_duration_unknown);
  e->counter("i2x_model_durations_learned_total", "Colour durations learned from the controller",
             c.heads.durations_learned);
}

}  // namespace

void StageHistogram::record(int64_t ns) {
  for (size_t b = 0; b < kBoundsNs.size(); ++b) buckets[b] += ns <= kBoundsNs[b] ? 1 : 0;
  ++count;
  sum_ns += ns;
  max_ns = std::max(max_ns, ns);
}

ViewFrame::ViewFrame(const ViewLimits& l)
    : limits(l),
      agent(static_cast<size_t>(l.agents)),
      history(static_cast<size_t>(l.agents) * kViewHistorySteps),
      points(static_cast<size_t>(l.agents) * static_cast<size_t>(l.modes) *
             static_cast<size_t>(l.future_steps)),
      heads(static_cast<size_t>(l.heads)) {}

TripleBuffer::TripleBuffer(const ViewLimits& limits) {
  for (auto& f : frames_) f = std::make_unique<ViewFrame>(limits);
}

void TripleBuffer::publish() {
  back_ = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel) & ~kFresh;
}

const ViewFrame& TripleBuffer::read() {
  if (middle_.load(std::memory_order_acquire) & kFresh) {
    front_ = middle_.exchange(front_, std::memory_order_acq_rel) & ~kFresh;
  }
  return *frames_[front_];
}

std::string render_metrics(const ViewFrame& f, const ViewStatic& site) {
  const ViewCounters& c = f.counters;
  Exposition e;
  e.counter("i2x_cycles_total", "Cycles run", c.cycle.cycles);
  e.counter("i2x_model_cycles_total", "Cycles whose predictions came from the model",
            c.cycle.model_cycles);
  e.family("i2x_fallback_cycles_total", "counter",
           "Cycles sent as the constant-velocity fallback, by cause");
  e.sample("i2x_fallback_cycles_total", c.cycle.fallback_deadline, label("cause", "deadline"));
  // As the summary splits them: a cycle with no agents is not a model failure.
  const uint64_t no_agents =
      std::min(c.has_model ? c.model.declined_no_agents : uint64_t{0}, c.cycle.fallback_failed);
  e.sample("i2x_fallback_cycles_total", no_agents, label("cause", "no_agents"));
  e.sample("i2x_fallback_cycles_total", c.cycle.fallback_failed - no_agents,
           label("cause", "model_failed"));
  e.sample("i2x_fallback_cycles_total", c.cycle.fallback_no_model, label("cause", "no_model"));
  e.counter("i2x_agent_predictions_total", "Agent predictions sent", c.cycle.agents_predicted);
  e.counter("i2x_payload_fragments_total", "Payload fragments sent", c.cycle.fragments);
  e.counter("i2x_payload_bytes_total", "Payload bytes sent", c.cycle.payload_bytes);
  e.gauge("i2x_payload_max_fragment_bytes", "Largest fragment so far",
          static_cast<double>(c.cycle.max_fragment_bytes));
  e.family("i2x_radio_messages_total", "counter",
           "Immediate-forward messages handed to the roadside radio, by outcome");
  e.sample("i2x_radio_messages_total", c.radio_sent, label("outcome", "sent"));
  e.sample("i2x_radio_messages_total", c.radio_refused, label("outcome", "refused"));
  e.sample("i2x_radio_messages_total", c.radio_send_failed, label("outcome", "send_failed"));
  e.counter("i2x_deadline_overruns_total", "Cycles that exceeded their deadline",
            c.deadline.overruns);
  e.family("i2x_dropped_total", "counter",
           "Agents, fragments and track messages dropped, by cause");
  const std::pair<const char*, uint64_t> drops[] = {
      {"agents_over_budget", c.cycle.agents_dropped_budget},
      {"agents_invalid", c.cycle.agents_invalid},
      {"encode_errors", c.cycle.encode_errors},
      {"send_failed", c.cycle.send_failed},
      {"tracks_rejected_capacity", c.tracks.rejected_capacity},
      {"tracks_evicted_for_capacity", c.tracks.evicted_for_capacity},
      {"tracks_rejected_duplicate", c.tracks.rejected_duplicate},
      {"tracks_rejected_non_finite", c.tracks.rejected_non_finite}};
  for (const auto& [cause, n] : drops) e.sample("i2x_dropped_total", n, label("cause", cause));
  input_family(&e, "i2x_input_rejected_total", "Input frames, lines and rows rejected, by cause",
               "cause", c.inputs.rejected);
  input_family(&e, "i2x_signal_input_total",
               "What the signal controller input accepted (frames, group updates, ...)", "count",
               c.inputs.signal);
  input_family(&e, "i2x_perception_input_total", "Perception frames and ticks without one", "count",
               c.inputs.feed);
  e.gauge("i2x_controller_stale", "1 when no valid controller update arrived within the timeout",
          f.controller_stale ? 1.0 : 0.0);
  e.gauge("i2x_controller_age_seconds", "Time since the newest controller update (-1: never)",
          f.controller_age_ns < 0 ? -1.0 : static_cast<double>(f.controller_age_ns) * 1e-9);
  e.gauge("i2x_cycle_agents", "Agents in the last cycle", f.agents);
  e.gauge("i2x_deadline_seconds", "The cycle's deadline", site.deadline_ms * 1e-3);
  e.gauge("i2x_http_publish_last_seconds",
          "Time the cycle thread spent handing the previous cycle to this endpoint",
          static_cast<double>(c.publish_last_ns) * 1e-9);
  e.gauge("i2x_http_publish_max_seconds", "The longest such hand-over so far",
          static_cast<double>(c.publish_max_ns) * 1e-9);
  latency_families(&e, f);
  model_families(&e, f, site);
  return e.take();
}

namespace {

// Millimetres (and microseconds) are plenty for a picture.
constexpr int kMm = 3;

void snapshot_header(const ViewFrame& f, const ViewStatic& site, JsonText* j) {
  j->key("board");
  j->string(site.board);
  j->key("numeric");
  site.numeric.empty() ? j->null() : j->string(site.numeric);
  j->key("published");
  j->boolean(f.any);
  j->key("cycle");
  j->integer(static_cast<int64_t>(f.cycle));
  j->key("time_ms");
  j->integer(static_cast<int64_t>(f.time_ms));
  j->key("predictor");
  j->string(f.predictor);
  j->key("used_model");
  j->boolean(f.used_model);
  j->key("modes");
  j->integer(f.modes);
  j->key("future_steps");
  j->integer(f.future_steps);
  j->key("latency_ms");
  j->begin_object();
  for (size_t s = 0; s < kStages; ++s) {
    j->key(runtime::to_string(static_cast<runtime::CycleStage>(s)));
    j->decimal(static_cast<double>(f.stage_ns[s]) * 1e-6, kMm);
  }
  j->end_object();
  j->key("scene_probabilities");
  j->begin_array();
  for (int k = 0; k < f.modes; ++k) j->decimal(f.scene_probability[static_cast<size_t>(k)], kMm);
  j->end_array();
  j->key("controller");
  j->begin_object();
  j->key("stale");
  j->boolean(f.controller_stale);
  j->key("age_s");
  j->decimal(f.controller_age_ns < 0 ? -1.0 : static_cast<double>(f.controller_age_ns) * 1e-9,
             2 * kMm);
  j->end_object();
  j->key("heads");
  j->begin_array();
  for (const HeadView& h : f.heads) {
    j->begin_object();
    j->key("color");
    j->integer(h.color);
    j->key("remaining_s");
    j->decimal(h.remaining_s, kMm);
    j->end_object();
  }
  j->end_array();
}

void points(const payload::Point* p, int n, JsonText* j) {
  j->begin_array();
  for (int i = 0; i < n; ++i) {
    j->begin_array();
    j->decimal(p[i].x, kMm);
    j->decimal(p[i].y, kMm);
    j->end_array();
  }
  j->end_array();
}

void snapshot_agent(const ViewFrame& f, int a, JsonText* j) {
  const AgentView& v = f.agent[static_cast<size_t>(a)];
  j->begin_object();
  j->key("id");
  j->integer(v.id);
  j->key("type");
  j->integer(v.type);
  const std::pair<const char*, float> state[] = {
      {"x", v.x}, {"y", v.y}, {"heading", v.heading}, {"speed", v.speed}};
  for (const auto& [name, value] : state) {
    j->key(name);
    j->decimal(value, kMm);
  }
  j->key("history");
  points(f.history_row(a), v.history, j);
  j->key("modes");
  j->begin_array();
  for (int k = 0; k < f.modes; ++k) {
    j->begin_object();
    j->key("probability");
    j->decimal(v.probability[static_cast<size_t>(k)], kMm);
    j->key("points");
    points(f.mode_row(a, k), f.future_steps, j);
    j->end_object();
  }
  j->end_array();
  j->end_object();
}

}  // namespace

std::string render_snapshot(const ViewFrame& f, const ViewStatic& site) {
  // About 13 bytes a point: sized once, no regrowth.
  const size_t points_total = static_cast<size_t>(f.agents) *
                              (kViewHistorySteps + static_cast<size_t>(f.modes * f.future_steps));
  JsonText j(1024 + 16 * points_total);
  j.begin_object();
  snapshot_header(f, site, &j);
  j.key("agents");
  j.begin_array();
  for (int a = 0; a < f.agents; ++a) snapshot_agent(f, a, &j);
  j.end_array();
  j.end_object();
  return j.take();
}

Health check_health(const ViewFrame& f, const ViewStatic& site, int64_t now_ns, bool finished) {
  Health h;
  std::string reasons;
  if (!f.any) reasons += "no cycle has run yet\n";
  if (finished) reasons += "the run has ended: no cycle is running\n";
  if (f.any && !finished) {
    const int64_t since_ns = now_ns - f.published_ns;
    // Two periods without a cycle: the cycle has missed its period.
    if (since_ns > 2 * static_cast<int64_t>(site.period_ms) * 1'000'000) {
      reasons += "no cycle for " + std::to_string(since_ns / 1'000'000) + " ms (period " +
                 std::to_string(site.period_ms) + " ms)\n";
    }
    const int64_t total_ns = f.stage_ns[static_cast<size_t>(runtime::CycleStage::kTotal)];
    if (total_ns > static_cast<int64_t>(site.period_ms) * 1'000'000) {
      reasons += "the last cycle took " + std::to_string(total_ns / 1'000'000) +
                 " ms, more than its period of " + std::to_string(site.period_ms) + " ms\n";
    }
  }
  if (f.any && f.controller_stale) {
    reasons += f.controller_age_ns < 0
                   ? std::string("controller stale: no valid update ever\n")
                   : "controller stale: no valid update for " +
                         std::to_string(f.controller_age_ns / 1'000'000) + " ms\n";
  }
  if (reasons.empty()) {
    h.body = "ok: cycle " + std::to_string(f.cycle) + ", controller update " +
             std::to_string(f.controller_age_ns / 1'000'000) + " ms ago\n";
    return h;
  }
  h.status = 503;
  h.body = reasons;
  return h;
}

std::string map_view_json(const runtime::SceneMap& map, const runtime::SignalHeadTable& table) {
  nlohmann::json lanes = nlohmann::json::array();
  for (const runtime::MapLane& lane : map.lanes) {
    nlohmann::json line = nlohmann::json::array();
    for (const auto& p : lane.centerline) {
      line.push_back({mm(static_cast<float>(p[0])), mm(static_cast<float>(p[1]))});
    }
    lanes.push_back({{"id", lane.id},
                     {"is_intersection", lane.is_intersection},
                     {"turn_direction", lane.turn_direction},
                     {"centerline", line}});
  }
  nlohmann::json heads = nlohmann::json::array();
  for (const runtime::SignalHead& h : table.heads) {
    heads.push_back({{"x", std::isfinite(h.x) ? nlohmann::json(mm(h.x)) : nlohmann::json()},
                     {"y", std::isfinite(h.y) ? nlohmann::json(mm(h.y)) : nlohmann::json()},
                     {"lane", h.lane_id},
                     {"direction", h.direction},
                     {"group", h.signal_group}});
  }
  return nlohmann::json{{"present", map.present},
                        {"center", {map.center[0], map.center[1]}},
                        {"lanes", lanes},
                        {"heads", heads}}
      .dump();
}

HttpView::HttpView(const ViewLimits& limits, ViewStatic site)
    : buffer_(limits), site_(std::move(site)) {}

HttpView::~HttpView() = default;

std::string HttpView::snapshot() {
  std::lock_guard<std::mutex> lock(read_mutex_);
  render_newest();
  return snapshot_;
}

bool HttpView::snapshot_after(int64_t* published_ns, std::string* out) {
  std::lock_guard<std::mutex> lock(read_mutex_);
  render_newest();
  // Nothing to stream before the first cycle (that frame says published: false).
  if (!buffer_.read().any || snapshot_ns_ == *published_ns) return false;
  *published_ns = snapshot_ns_;
  *out = snapshot_;
  return true;
}

void HttpView::render_newest() {
  const ViewFrame& f = buffer_.read();
  if (f.published_ns != snapshot_ns_) {
    snapshot_ = render_snapshot(f, site_);
    snapshot_ns_ = f.published_ns;
  }
}

void HttpView::record_latency(const runtime::CycleResult& r) {
  for (size_t s = 0; s < kStages; ++s) latency_[s].record(r.stage_ns[s]);
}

bool HttpView::start(const std::string& host, uint16_t port, std::string* error) {
  endpoint_ = std::make_unique<HttpEndpoint>(this);
  if (!endpoint_->start(host, port, error)) return false;
  port_ = endpoint_->port();
  return true;
}

}  // namespace i2x::rsu_app
