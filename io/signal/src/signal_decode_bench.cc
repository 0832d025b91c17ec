// Cost of each decoder per item on this machine:
//   cmake --build --preset host-release --target signal_decode_bench &&
//   build/host-release/io/signal/signal_decode_bench
#include <benchmark/benchmark.h>

#include <fstream>
#include <iterator>
#include <vector>

#include "i2x/io/candump.h"
#include "i2x/io/serial_protocol.h"
#include "i2x/io/signal_can_codec.h"
#include "i2x/io/signal_tracker.h"
#include "i2x/io/tscbm.h"

namespace i2x::io {
namespace {

SignalCanCodec make_codec() {
  std::string error;
  return *SignalCanCodec::create(*load_dbc(I2X_SIGNAL_DBC).dbc, &error);
}

SignalGroupState sample_group(uint8_t id) {
  SignalGroupState g;
  g.group_id = id;
  g.event_state = EventState::kProtectedMovementAllowed;
  g.likely_end_s = 12.3f;
  g.min_end_s = 10.0f;
  return g;
}

void BM_DecodeStateFrame(benchmark::State& state) {
  SignalCanCodec codec = make_codec();
  const CanFrame frame = codec.encode_state(sample_group(5));
  CanDecodeResult out;
  for (auto _ : state) {
    codec.decode(frame, 0, &out);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_DecodeStateFrame);

void BM_DecodeFdFrameOf8Groups(benchmark::State& state) {
  SignalCanCodec codec = make_codec();
  std::vector<SignalGroupState> groups;
  for (uint8_t i = 1; i <= 8; ++i) groups.push_back(sample_group(i));
  const CanFrame frame = codec.encode_state_fd(groups);
  CanDecodeResult out;
  for (auto _ : state) {
    codec.decode(frame, 0, &out);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_DecodeFdFrameOf8Groups);

void BM_ParseCandumpLine(benchmark::State& state) {
  CanFrame f;
  CandumpError e{};
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        parse_candump_line("(1721238398.773000) can0 300#05362C010A00FFFF", &f, &e));
  }
}
BENCHMARK(BM_ParseCandumpLine);

void BM_SerialFrameOf32Groups(benchmark::State& state) {
  const SignalCanCodec codec = make_codec();
  std::vector<uint8_t> payload(256);
  for (int i = 0; i < 32; ++i)
    codec.encode_record(sample_group(static_cast<uint8_t>(i + 1)),
                        std::span(payload).subspan(static_cast<size_t>(i) * 8, 8));
  std::vector<uint8_t> frame(static_cast<size_t>(kSerialMaxFrame));
  frame.resize(static_cast<size_t>(encode_serial_frame(0, payload, frame)));
  SerialFramer framer;
  std::array<SignalGroupState, kMaxSignalGroups> groups{};
  for (auto _ : state) {
    framer.feed(frame, [&](uint8_t, std::span<const uint8_t> p) {
      benchmark::DoNotOptimize(decode_serial_payload(codec, p, 0, groups, &framer));
    });
  }
}
BENCHMARK(BM_SerialFrameOf32Groups);

void BM_DecodeRealTscbm(benchmark::State& state) {
  std::ifstream file(std::string(I2X_SHARED_DATA) + "/tscbm/spat_1721238398773.bin",
                     std::ios::binary);
  const std::vector<uint8_t> blob{std::istreambuf_iterator<char>(file),
                                  std::istreambuf_iterator<char>()};
  const auto mapping = one_to_one_tscbm_mapping(16);
  std::string error;
  auto decoder = TscbmDecoder::create(mapping, &error);
  std::array<SignalGroupState, kMaxSignalGroups> out{};
  for (auto _ : state) benchmark::DoNotOptimize(decoder->decode(blob, 0, out));
}
BENCHMARK(BM_DecodeRealTscbm);

void BM_TrackerSnapshotOf32Groups(benchmark::State& state) {
  SignalTracker tracker;
  for (uint8_t i = 1; i <= 32; ++i) tracker.update(sample_group(i));
  SignalSnapshot s;
  int64_t now = 0;
  for (auto _ : state) {
    tracker.snapshot(now += 1000, &s);
    benchmark::DoNotOptimize(s);
  }
}
BENCHMARK(BM_TrackerSnapshotOf32Groups);

}  // namespace
}  // namespace i2x::io
