// i2x-track-feed: plays a V2X-Seq tracks CSV as the UDP track feed
// (tracks.fbs), one frame per period, as a roadside perception stack would
// send it. For integration tests and for trying `i2x-rsu live --tracks-udp`.
//
//   i2x-track-feed --tracks tracks.csv --to 127.0.0.1:47200 [--period-ms 100] [--frames N]
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>

#include "i2x/io/udp_socket.h"
#include "i2x/tracks/track_feed.h"
#include "i2x/tracks/tracks_csv.h"

int main(int argc, char** argv) {
  CLI::App app{"Send a tracks CSV as the i2x UDP track feed"};
  std::string tracks_path, to;
  int period_ms = 100;
  size_t max_frames = 0;
  uint32_t sensor_id = 1;
  app.add_option("--tracks", tracks_path, "V2X-Seq tracks CSV")->required();
  app.add_option("--to", to, "HOST:PORT (IPv4) of the feed's receiver")->required();
  app.add_option("--period-ms", period_ms, "one frame per period")->check(CLI::Range(1, 60'000));
  app.add_option("--frames", max_frames, "stop after this many frames (0: the whole file)");
  app.add_option("--sensor-id", sensor_id, "sensor id in every frame");
  CLI11_PARSE(app, argc, argv);

  const auto colon = to.rfind(':');
  const std::string port_text = colon == std::string::npos ? "" : to.substr(colon + 1);
  if (port_text.empty() || port_text.find_first_not_of("0123456789") != std::string::npos ||
      port_text.size() > 5 || std::stoul(port_text) > 65535) {
    std::fprintf(stderr, "i2x-track-feed: --to %s: want HOST:PORT\n", to.c_str());
    return 2;
  }
  std::string error;
  i2x::tracks::TracksCsvReplay csv;
  if (!csv.load(tracks_path, &error)) {
    std::fprintf(stderr, "i2x-track-feed: %s\n", error.c_str());
    return 1;
  }
  i2x::io::UdpSocket socket;
  if (!socket.open_sender(to.substr(0, colon), static_cast<uint16_t>(std::stoul(port_text)),
                          &error)) {
    std::fprintf(stderr, "i2x-track-feed: %s\n", error.c_str());
    return 1;
  }
  i2x::tracks::TrackFeedEncoder encoder(sensor_id);
  const size_t frames =
      max_frames > 0 ? std::min(max_frames, csv.frame_count()) : csv.frame_count();
  auto buffer = std::make_unique<i2x::tracks::TrackFrame>();
  const auto start = std::chrono::steady_clock::now();
  for (size_t i = 0; i < frames; ++i) {
    std::this_thread::sleep_until(start +
                                  std::chrono::milliseconds(period_ms) * static_cast<int64_t>(i));
    csv.copy_frame(i, buffer.get());
    const i2x::tracks::TrackFrame& frame = *buffer;
    socket.send(
        encoder.encode(frame, static_cast<uint64_t>(std::llround(frame.timestamp_s * 1e3))));
  }
  const auto& c = socket.counters();
  std::printf("i2x-track-feed: %llu frames sent, %llu failed\n",
              static_cast<unsigned long long>(c.sent),
              static_cast<unsigned long long>(c.send_failed));
  return c.send_failed == 0 ? 0 : 1;
}
