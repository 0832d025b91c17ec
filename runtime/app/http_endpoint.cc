// i2x-rsu --http: the routes (http_endpoint.h).
#include "http_endpoint.h"

#include <httplib.h>
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>

#include "http_view.h"

namespace i2x::rsu_app {

namespace {

constexpr int kServerNice = 10;

int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

HttpEndpoint::HttpEndpoint(HttpView* view)
    : view_(view), server_(std::make_unique<httplib::Server>()) {}

HttpEndpoint::~HttpEndpoint() {
  server_->stop();
  if (thread_.joinable()) thread_.join();
}

void HttpEndpoint::route() {
  HttpView* view = view_;
  // A few workers: a scraper, the page and a curl at once (a kept-alive
  // connection holds its worker); more would only take CPU from the cycle on
  // a small board. Requests are untrusted: short, bounded, soon timed out.
  server_->new_task_queue = [] { return new httplib::ThreadPool(4); };
  server_->set_keep_alive_timeout(2);
  server_->set_read_timeout(2, 0);
  server_->set_write_timeout(2, 0);
  server_->set_payload_max_length(4096);
  server_->Get("/metrics", [view](const httplib::Request&, httplib::Response& res) {
    res.set_content(
        view->with_frame([view](const ViewFrame& f) { return render_metrics(f, view->site()); }),
        "text/plain; version=0.0.4; charset=utf-8");
  });
  server_->Get("/healthz", [view](const httplib::Request&, httplib::Response& res) {
    const Health h = view->with_frame([view](const ViewFrame& f) {
      return check_health(f, view->site(), steady_ns(), view->finished());
    });
    res.status = h.status;
    res.set_content(h.body, "text/plain; charset=utf-8");
  });
  server_->Get("/snapshot", [view](const httplib::Request&, httplib::Response& res) {
    res.set_content(
        view->with_frame([view](const ViewFrame& f) { return render_snapshot(f, view->site()); }),
        "application/json");
    res.set_header("Cache-Control", "no-store");
  });
  server_->Get("/map", [view](const httplib::Request&, httplib::Response& res) {
    res.set_content(view->site().map_json, "application/json");
  });
  server_->Get("/", [](const httplib::Request&, httplib::Response& res) {
    const std::string_view page = live_view_page();
    res.set_content(page.data(), page.size(), "text/html; charset=utf-8");
  });
}

bool HttpEndpoint::start(const std::string& host, uint16_t port, std::string* error) {
  route();
  const int bound =
      port == 0 ? server_->bind_to_any_port(host) : (server_->bind_to_port(host, port) ? port : -1);
  if (bound <= 0) {
    *error = "cannot listen on " + host + ":" + std::to_string(port);
    return false;
  }
  port_ = static_cast<uint16_t>(bound);
  thread_ = std::thread([this] {
    // The server gives way to the cycle: a lower priority for this thread
    // and the workers it starts (Linux keeps nice per thread and hands it to
    // the threads a thread creates). Best effort: a failure only means the
    // server competes at the cycle's own priority.
    setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), kServerNice);
    server_->listen_after_bind();
  });
  return true;
}

}  // namespace i2x::rsu_app
