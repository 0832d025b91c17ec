// Arbitrary frames through the DBC-driven codec and the tracker. Input: byte 0
// frame flags, byte 1 picks the id (0..2: the DBC's messages, else bytes 1-2
// as a raw id), the rest is the payload.
#include <algorithm>
#include <cstdlib>
#include <string>

#include "i2x/io/signal_can_codec.h"
#include "i2x/io/signal_tracker.h"

namespace {

i2x::io::SignalCanCodec& codec() {
  static i2x::io::SignalCanCodec c = [] {
    const i2x::io::DbcParseResult dbc = i2x::io::load_dbc(I2X_SIGNAL_DBC);
    std::string error;
    if (!dbc.dbc) std::abort();
    auto made = i2x::io::SignalCanCodec::create(*dbc.dbc, &error);
    if (!made) std::abort();
    return std::move(*made);
  }();
  return c;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace i2x::io;
  if (size < 3) return 0;
  CanFrame f;
  f.fd = data[0] & 1;
  f.extended = data[0] & 2;
  f.remote = data[0] & 4;
  f.error = data[0] & 8;
  const auto ids = codec().ids();
  f.id = data[1] < ids.size() ? ids[data[1]] : ((data[1] << 8 | data[2]) & 0x7FF);
  f.length = static_cast<uint8_t>(std::min<size_t>(size - 3, 64));
  std::copy_n(data + 3, f.length, f.data.begin());
  static SignalTracker tracker;
  static int64_t now = 0;
  now += 10'000'000;
  CanDecodeResult out;
  codec().decode(f, now, &out);
  if (out.group_count < 0 || out.group_count > CanDecodeResult::kMaxGroups) std::abort();
  for (int i = 0; i < out.group_count; ++i) {
    const SignalGroupState& g = out.groups[static_cast<size_t>(i)];
    if (g.group_id < 1 || g.group_id > kMaxSignalGroups) std::abort();
    if (g.color != color_of(g.event_state)) std::abort();
    if (g.likely_end_s < -1.0f || g.min_end_s < -1.0f || g.max_end_s < -1.0f) std::abort();
    if (!tracker.update(g)) std::abort();
  }
  if (out.has_heartbeat) tracker.heartbeat(now);
  const SignalSnapshot s = tracker.snapshot(now);
  if ((out.has_heartbeat || out.group_count > 0) && (s.controller_stale || s.age_ns != 0))
    std::abort();
  return 0;
}
