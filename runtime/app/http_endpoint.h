// i2x-rsu --http: the HTTP server (Debian's cpp-httplib) on its own threads,
// rendering what the cycle published (http_view.h). Internal to i2x-rsu.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <thread>

namespace httplib {
class Server;
class DataSink;
}  // namespace httplib

namespace i2x::rsu_app {

class HttpView;

// The live view (runtime/app/web/index.html), built into the executable.
std::string_view live_view_page();

class HttpEndpoint {
 public:
  explicit HttpEndpoint(HttpView* view);
  ~HttpEndpoint();  // stops serving and joins the server thread
  HttpEndpoint(const HttpEndpoint&) = delete;
  HttpEndpoint& operator=(const HttpEndpoint&) = delete;

  // Binds HOST:PORT (0: any free port) and serves from a thread of its own.
  bool start(const std::string& host, uint16_t port, std::string* error);
  uint16_t port() const { return port_; }

  // Live views streaming /events at once (each holds a worker thread).
  static constexpr int kMaxStreams = 2;

 private:
  void route();
  void route_events();
  // One /events event: the next published frame's snapshot, or a keep-alive
  // comment after a quiet while; false once the server stops or the write fails.
  bool next_event(int64_t* last_published_ns, httplib::DataSink& sink);

  HttpView* view_;
  std::atomic<int> streams_{0};
  std::unique_ptr<httplib::Server> server_;
  std::thread thread_;
  uint16_t port_ = 0;
};

}  // namespace i2x::rsu_app
