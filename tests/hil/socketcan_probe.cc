// Runs inside the HIL VM: reads the controller's frames from a real SocketCAN
// interface (vcan0) through the runtime's SocketCanSource and decodes them
// with the DBC codec. Writes every received frame in candump -L form (so the
// host can compare it with the replayed log) and one JSON summary line of
// what the codec accepted and rejected, per cause.
//
//   socketcan_probe IFACE DBC SECONDS FRAMES_OUT SUMMARY_OUT
#include <cinttypes>
#include <cstdio>
#include <ctime>
#include <string>

#include "i2x/io/dbc.h"
#include "i2x/io/signal_can_codec.h"
#include "i2x/io/socketcan_source.h"

namespace {

int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void write_frame(std::FILE* out, const char* iface, const i2x::io::CanFrame& f) {
  std::fprintf(out, "(%" PRId64 ".%06" PRId64 ") %s ", f.timestamp_ns / 1'000'000'000,
               (f.timestamp_ns % 1'000'000'000) / 1000, iface);
  if (f.error) {
    std::fprintf(out, "%08" PRIX32 "#", f.id | 0x20000000u);
  } else if (f.extended) {
    std::fprintf(out, "%08" PRIX32 "#", f.id);
  } else {
    std::fprintf(out, "%03" PRIX32 "#", f.id);
  }
  if (f.fd) std::fprintf(out, "#0");
  for (const uint8_t b : f.payload()) std::fprintf(out, "%02X", b);
  std::fprintf(out, "\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: %s IFACE DBC SECONDS FRAMES_OUT SUMMARY_OUT\n", argv[0]);
    return 2;
  }
  const char* iface = argv[1];
  const auto parsed = i2x::io::load_dbc(argv[2]);
  if (!parsed.dbc) {
    std::fprintf(stderr, "probe: %s: %s\n", argv[2], parsed.error.c_str());
    return 1;
  }
  std::string error;
  auto codec = i2x::io::SignalCanCodec::create(*parsed.dbc, &error);
  if (!codec) {
    std::fprintf(stderr, "probe: codec: %s\n", error.c_str());
    return 1;
  }
  i2x::io::SocketCanConfig config;
  config.interface = iface;  // no id filter: the probe sees (and counts) everything
  auto source = i2x::io::SocketCanSource::open(config, &error);
  if (!source) {
    std::fprintf(stderr, "probe: %s\n", error.c_str());
    return 1;
  }
  std::FILE* frames = std::fopen(argv[4], "w");
  std::FILE* summary = std::fopen(argv[5], "w");
  if (!frames || !summary) {
    std::fprintf(stderr, "probe: cannot write outputs\n");
    return 1;
  }
  std::printf("probe: listening on %s\n", iface);
  std::fflush(stdout);

  const int64_t end = monotonic_ns() + static_cast<int64_t>(std::stod(argv[3]) * 1e9);
  uint64_t received = 0, groups = 0, heartbeats = 0, error_frames = 0;
  i2x::io::CanFrame frame;
  i2x::io::CanDecodeResult result;
  while (monotonic_ns() < end) {
    if (!source->wait_readable(50)) continue;
    for (;;) {
      const auto status = source->read(&frame);
      if (status != i2x::io::ReadStatus::kFrame) break;
      ++received;
      if (frame.error) ++error_frames;
      write_frame(frames, iface, frame);
      codec->decode(frame, frame.timestamp_ns, &result);
      groups += static_cast<uint64_t>(result.group_count);
      heartbeats += result.has_heartbeat ? 1 : 0;
    }
  }
  std::fprintf(summary,
               "{\"received\":%" PRIu64 ",\"accepted\":%" PRIu64 ",\"groups\":%" PRIu64
               ",\"heartbeats\":%" PRIu64 ",\"error_frames\":%" PRIu64 ",\"rejected\":{",
               received, codec->accepted_frames(), groups, heartbeats, error_frames);
  for (int e = 0; e < static_cast<int>(i2x::io::CanError::kCount); ++e) {
    const auto cause = static_cast<i2x::io::CanError>(e);
    std::fprintf(summary, "%s\"%s\":%" PRIu64, e ? "," : "", i2x::io::to_string(cause),
                 codec->count(cause));
  }
  std::fprintf(summary, "}}\n");
  std::fclose(frames);
  std::fclose(summary);
  return 0;
}
