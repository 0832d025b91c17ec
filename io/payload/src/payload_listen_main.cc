// Example vehicle-side receiver: listens for prediction fragments on UDP,
// reassembles cycles and prints one line per cycle (and the counters on exit).
//
//   i2x-payload-listen --port 47100 [--bind 127.0.0.1] [--seconds 10] [--capture file]
#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <vector>

#include "i2x/io/udp_socket.h"
#include "i2x/payload/capture.h"
#include "i2x/payload/prediction_receiver.h"

namespace {

int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void print_cycle(const i2x::payload::ReceivedCycle& c) {
  int best_scene = 0;
  for (int k = 1; k < c.num_scenes; ++k) {
    if (c.scene_probabilities[static_cast<size_t>(k)] >
        c.scene_probabilities[static_cast<size_t>(best_scene)]) {
      best_scene = k;
    }
  }
  std::printf("rsu %u cycle %u: %s, %d/%d fragments, %zu agents, most likely scene %d (p=%.2f)\n",
              c.rsu_id, c.cycle, c.complete ? "complete" : "partial",
              __builtin_popcountll(c.fragments_received), c.fragment_count, c.agents.size(),
              best_scene,
              static_cast<double>(c.scene_probabilities[static_cast<size_t>(best_scene)]));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Receive and reassemble i2x V2X prediction payloads"};
  std::string bind = "127.0.0.1";
  uint16_t port = 47100;
  double seconds = 10.0;
  std::string capture_path;
  app.add_option("--bind", bind, "IPv4 address to listen on");
  app.add_option("--port", port, "UDP port");
  app.add_option("--seconds", seconds, "how long to listen");
  app.add_option("--capture", capture_path, "append every datagram to this capture file");
  CLI11_PARSE(app, argc, argv);

  std::string error;
  i2x::io::UdpSocket socket;
  if (!socket.open_receiver(bind, port, &error)) {
    std::fprintf(stderr, "i2x-payload-listen: %s\n", error.c_str());
    return 1;
  }
  i2x::payload::CaptureWriter capture;
  if (!capture_path.empty()) {
    if (!capture.open(capture_path, &error)) {
      std::fprintf(stderr, "i2x-payload-listen: %s\n", error.c_str());
      return 1;
    }
  }
  i2x::payload::PredictionReceiver receiver({}, print_cycle);
  std::vector<uint8_t> buffer(i2x::payload::kMaxMtu);
  const int64_t end = now_ns() + static_cast<int64_t>(seconds * 1e9);
  while (now_ns() < end) {
    if (socket.wait_readable(50)) {
      while (const size_t n = socket.receive(buffer)) {
        if (!capture_path.empty()) capture.write({buffer.data(), n});
        const auto status = receiver.accept({buffer.data(), n}, now_ns());
        if (status != i2x::payload::FragmentStatus::kAccepted) {
          std::printf("rejected fragment: %s\n", i2x::payload::fragment_status_name(status));
        }
      }
    }
    receiver.expire(now_ns());
  }
  const auto& c = receiver.counters();
  std::printf("cycles: %llu complete, %llu partial; fragments:",
              static_cast<unsigned long long>(c.cycles_complete),
              static_cast<unsigned long long>(c.cycles_incomplete));
  for (int s = 0; s < i2x::payload::kFragmentStatusCount; ++s) {
    std::printf(" %s=%llu",
                i2x::payload::fragment_status_name(static_cast<i2x::payload::FragmentStatus>(s)),
                static_cast<unsigned long long>(c.fragments[static_cast<size_t>(s)]));
  }
  std::printf("\n");
  return 0;
}
