// Arbitrary bytes as a TSCBM datagram through a mapping that uses every output.
#include <cstdlib>
#include <string>
#include <vector>

#include "i2x/io/tscbm.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace i2x::io;
  static TscbmDecoder decoder = [] {
    std::vector<TscbmMapping> mapping;
    for (uint8_t p = 1; p <= 10; ++p)
      mapping.push_back({p, p, TscbmOutput::kVehiclePhase, Movement::kStraight, p % 2 == 0});
    for (uint8_t p = 1; p <= 10; ++p)
      mapping.push_back({p, static_cast<uint8_t>(10 + p), TscbmOutput::kPedestrianPhase,
                         Movement::kPedestrian, false});
    for (uint8_t p = 1; p <= 12; ++p)
      mapping.push_back(
          {p, static_cast<uint8_t>(20 + p), TscbmOutput::kOverlap, Movement::kRight, false});
    std::string error;
    auto d = TscbmDecoder::create(mapping, &error);
    if (!d) std::abort();
    return *d;
  }();
  std::array<SignalGroupState, kMaxSignalGroups> out{};
  const int n = decoder.decode(std::span(data, size), 0, out);
  if (n < 0 || n > kMaxSignalGroups) std::abort();
  if (n > 0 && size != kTscbmShortSize && size != kTscbmLongSize) std::abort();
  for (int i = 0; i < n; ++i) {
    const SignalGroupState& g = out[static_cast<size_t>(i)];
    if (g.color != color_of(g.event_state)) std::abort();
    if (g.min_end_s >= 0 && g.max_end_s >= 0 && g.min_end_s > g.max_end_s) std::abort();
  }
  return 0;
}
