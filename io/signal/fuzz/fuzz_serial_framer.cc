// Arbitrary bytes, split at fuzzer-chosen points, through the serial framer and
// the record decoder: frames come out whole and CRC-valid, or are counted.
#include <algorithm>
#include <cstdlib>
#include <string>

#include "i2x/io/serial_protocol.h"

namespace {

const i2x::io::SignalCanCodec& codec() {
  static const i2x::io::SignalCanCodec c = [] {
    std::string error;
    auto made = i2x::io::SignalCanCodec::create(*i2x::io::load_dbc(I2X_SIGNAL_DBC).dbc, &error);
    if (!made) std::abort();
    return std::move(*made);
  }();
  return c;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace i2x::io;
  if (size < 1) return 0;
  SerialFramer framer;
  std::array<SignalGroupState, kMaxSignalGroups> groups{};
  auto on_frame = [&](uint8_t, std::span<const uint8_t> payload) {
    if (payload.size() > static_cast<size_t>(kSerialMaxPayload)) std::abort();
    const int n = decode_serial_payload(codec(), payload, 0, groups, &framer);
    for (int i = 0; i < n; ++i)
      if (groups[static_cast<size_t>(i)].group_id < 1) std::abort();
  };
  // Byte 0 sets the read size, so the same stream is tried in many splits.
  const size_t chunk = 1 + data[0] % 97;
  std::span<const uint8_t> rest(data + 1, size - 1);
  while (!rest.empty()) {
    const size_t n = std::min(chunk, rest.size());
    framer.feed(rest.first(n), on_frame);
    rest = rest.subspan(n);
  }
  framer.flush(on_frame);
  if (framer.pending_bytes() != 0) std::abort();
  return 0;
}
