// i2x-rsu --http: the Service's side of the endpoint (service.h): start it,
// publish each cycle's numbers and pictures, hold it open after the run.
#include <algorithm>
#include <chrono>
#include <thread>

#include "http_view.h"
#include "service.h"

namespace i2x::rsu_app {

namespace {

int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

Service::Service() = default;
Service::~Service() = default;

void add_http_options(CLI::App* app, CommonOptions* o) {
  app->add_option("--http", o->http,
                  "Serve /metrics (Prometheus), /healthz, /snapshot, /map and the live view (/) "
                  "on HOST:PORT (port 0: any free one, logged)");
  app->add_flag("--http-hold", o->http_hold,
                "After the run and its summary, keep serving --http until SIGINT/SIGTERM");
}

bool Service::start_http(const CommonOptions& o) {
  if (o.http.empty()) return true;
  std::string host, error;
  uint16_t port = 0;
  if (!split_host_port(o.http, &host, &port)) return fail("--http " + o.http + ": want HOST:PORT");
  runtime::SceneMap map;
  if (!o.map.empty() && !runtime::load_map_json(o.map, &map, &error)) return fail(error);
  runtime::SignalHeadTable heads = head_table;
  if (heads.heads.empty() && !o.signal_heads.empty() &&
      !runtime::load_signal_heads_csv(o.signal_heads, map, &heads, &error)) {
    return fail(error);
  }
  ViewStatic site;
  site.period_ms = board.period_ms;
  site.deadline_ms = board.deadline_ms;
  site.board = board.name;
  if (model.predictor) {
    const auto sizes = model.predictor->sizes();
    site.model_sizes.assign(sizes.begin(), sizes.end());
    site.numeric = numeric_name(model.numeric);
  }
  site.map_json = map_view_json(map, heads);
  for (const runtime::SignalHead& h : heads.heads) site.head_groups.push_back(h.signal_group);
  ViewLimits limits;
  limits.agents = board.n_max;
  limits.modes = std::clamp(card.sizes.k, 1, payload::kMaxModes);
  limits.future_steps = std::clamp(card.sizes.t_f, 1, payload::kMaxFutureSteps);
  limits.heads = static_cast<int>(heads.heads.size());
  http = std::make_unique<HttpView>(limits, std::move(site));
  history_scratch_.resize(static_cast<size_t>(card.sizes.t_h));
  if (!http->start(host, port, &error)) return fail("--http " + o.http + ": " + error);
  log_event("http", "serving http://" + host + ":" + std::to_string(http->port()) +
                        "/ (/metrics /healthz /snapshot /map)");
  http_hold_ = o.http_hold;
  return true;
}

void Service::publish(const runtime::CycleResult& r, const io::SignalSnapshot& s) {
  if (!http) return;
  const int64_t start_ns = steady_ns();
  http->record_latency(r);
  ViewFrame& f = http->back();
  f.any = true;
  f.cycle = r.cycle;
  f.time_ms = r.time_ms;
  f.published_ns = start_ns;
  f.used_model = r.used_model;
  f.predictor = cycle->last_predictor();
  f.modes = std::min(r.modes, f.limits.modes);
  f.future_steps = std::min(r.future_steps, f.limits.future_steps);
  f.stage_ns = r.stage_ns;
  f.scene_probability = cycle->last_scene_probabilities();
  f.controller_stale = s.controller_stale;
  f.controller_age_ns = s.age_ns;
  publish_agents(&f);
  publish_heads(s, &f);
  publish_counters(&f);
  http->publish();
  http->record_publish(steady_ns() - start_ns);
}

void Service::publish_agents(ViewFrame* f) {
  const auto predictions = cycle->last_predictions();
  const runtime::TrackTable& tracks = cycle->tracks();
  f->agents = std::min(static_cast<int>(predictions.size()), f->limits.agents);
  for (int a = 0; a < f->agents; ++a) {
    const payload::AgentPrediction& p = predictions[static_cast<size_t>(a)];
    AgentView& v = f->agent[static_cast<size_t>(a)];
    v.id = p.track_id;
    v.type = static_cast<uint8_t>(p.type);
    v.x = p.pose.position.x;
    v.y = p.pose.position.y;
    v.heading = p.pose.heading_rad;
    v.speed = p.pose.speed_m_s;
    for (int k = 0; k < f->modes; ++k) {
      v.probability[static_cast<size_t>(k)] = p.modes[static_cast<size_t>(k)].probability;
      std::copy_n(p.modes[static_cast<size_t>(k)].points.begin(), f->future_steps,
                  f->mode_row(a, k));
    }
    // The newest valid steps of its track, oldest first.
    v.history = 0;
    const int slot = tracks.find(p.track_id);
    if (slot < 0) continue;
    tracks.history(slot, history_scratch_);
    payload::Point* row = f->history_row(a);
    const int steps = static_cast<int>(history_scratch_.size());
    for (int h = std::max(0, steps - kViewHistorySteps); h < steps; ++h) {
      const runtime::HistoryStep& m = history_scratch_[static_cast<size_t>(h)].motion;
      if (m.valid) row[v.history++] = {m.position.x, m.position.y};
    }
  }
}

void Service::publish_heads(const io::SignalSnapshot& s, ViewFrame* f) {
  const std::vector<int>& groups = http->site().head_groups;
  for (size_t h = 0; h < f->heads.size() && h < groups.size(); ++h) {
    HeadView& v = f->heads[h];
    const int g = groups[h];
    if (s.controller_stale || g < 1 || g > io::kMaxSignalGroups) {
      v = {};
      continue;
    }
    const io::SignalGroupState& state = s.groups[static_cast<size_t>(g - 1)];
    v.color = static_cast<uint8_t>(state.color);
    v.remaining_s = state.likely_end_s;
  }
}

void Service::publish_counters(ViewFrame* f) {
  ViewCounters& c = f->counters;
  c.cycle = cycle->counters();
  c.tracks = cycle->tracks().counters();
  c.deadline = cycle->deadline().counters();
  c.radio_sent = sinks_.radio_counters.sent;
  c.radio_refused = sinks_.radio_counters.refused;
  c.radio_send_failed = sinks_.radio_counters.send_failed;
  c.latency = http->latency();
  c.publish_last_ns = http->publish_last_ns();
  c.publish_max_ns = http->publish_max_ns();
  c.has_model = model.core != nullptr;
  if (c.has_model) {
    c.model = model.core->counters();
    c.heads = model.heads->counters();
  }
  if (http->count_inputs) http->count_inputs(&c.inputs);
}

int Service::hold_http(int exit_code) {
  if (!http) return exit_code;
  http->mark_finished();
  if (!http_hold_) return exit_code;
  log_event("http", "the run has ended; serving until SIGINT/SIGTERM (--http-hold)");
  while (!stop_requested()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  return exit_code;
}

}  // namespace i2x::rsu_app
