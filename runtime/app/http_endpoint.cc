// i2x-rsu --http: the routes (http_endpoint.h).
#include "http_endpoint.h"

#include <httplib.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>

#include "http_view.h"

namespace i2x::rsu_app {

namespace {

constexpr int kServerNice = 10;

// The server gives way to the cycle: this thread and the workers it starts
// (Linux keeps the policy and nice per thread and hands them to the threads a
// thread creates) leave a real-time policy the service may run under
// (boards/systemd/i2x-rsu.service: SCHED_FIFO) for SCHED_OTHER at nice 10.
// Lowering one's own priority needs no privilege; should it fail anyway, the
// server only competes at the cycle's priority, so it is not an error.
void give_way_to_the_cycle() {
  const sched_param normal{};
  pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal);
  setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), kServerNice);
}

// Debian's cpp-httplib (0.11.4) compresses a response whose type is exactly
// "application/json" with Brotli at quality 11 when the client accepts br, as
// every browser does: the live view's 80 kB snapshot then cost the endpoint's
// workers about 60 % of a core at 10 Hz, on the cores the cycle runs on. JSON
// goes uncompressed (a cheap gzip is not on offer): the library compresses
// only the exact type, so the charset parameter keeps it out
// (http_view_test checks that a br-accepting client gets no Content-Encoding).
constexpr const char* kJsonUncompressed = "application/json; charset=utf-8";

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
    res.set_content(view->snapshot(), kJsonUncompressed);
    res.set_header("Cache-Control", "no-store");
  });
  route_events();
  server_->Get("/map", [view](const httplib::Request&, httplib::Response& res) {
    res.set_content(view->site().map_json, kJsonUncompressed);
  });
  server_->Get("/", [](const httplib::Request&, httplib::Response& res) {
    const std::string_view page = live_view_page();
    res.set_content(page.data(), page.size(), "text/html; charset=utf-8");
  });
}

// /events: /snapshot as Server-Sent Events, one event per published frame.
// One long response instead of a request every cycle: in headless Chromium
// each request cost about 6 % of a core at 10 Hz whatever its size, the
// stream a quarter of that. Each stream holds a worker, so at most
// kMaxStreams at once; beyond that 503, and the page polls /snapshot.
void HttpEndpoint::route_events() {
  server_->Get("/events", [this](const httplib::Request&, httplib::Response& res) {
    if (streams_.fetch_add(1) >= kMaxStreams) {
      streams_.fetch_sub(1);
      res.status = 503;
      res.set_content("too many live views streaming; poll /snapshot\n",
                      "text/plain; charset=utf-8");
      return;
    }
    res.set_header("Cache-Control", "no-store");
    auto last = std::make_shared<int64_t>(-1);
    res.set_chunked_content_provider(
        "text/event-stream",
        [this, last](size_t, httplib::DataSink& sink) { return next_event(last.get(), sink); },
        [this](bool) { streams_.fetch_sub(1); });
  });
}

bool HttpEndpoint::next_event(int64_t* last_published_ns, httplib::DataSink& sink) {
  // A new frame is looked for every 20 ms (the cycle thread signals nothing:
  // it never waits and never wakes anyone); after 2 s without one a comment
  // goes out, so a closed page is noticed by its failed write.
  constexpr auto kLook = std::chrono::milliseconds(20);
  constexpr int kLooksBeforeKeepAlive = 100;
  std::string json;
  for (int look = 0; server_->is_running(); ++look) {
    if (view_->snapshot_after(last_published_ns, &json)) {
      return sink.write("data: ", 6) && sink.write(json.data(), json.size()) &&
             sink.write("\n\n", 2);
    }
    if (look == kLooksBeforeKeepAlive) return sink.write(": keep-alive\n\n", 14);
    std::this_thread::sleep_for(kLook);
  }
  return false;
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
    give_way_to_the_cycle();
    server_->listen_after_bind();
  });
  return true;
}

}  // namespace i2x::rsu_app
