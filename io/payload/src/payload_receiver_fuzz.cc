// Feeds arbitrary bytes to the receiver; it must reject or accept, never crash.
#include <cstddef>
#include <cstdint>

#include "i2x/payload/prediction_receiver.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // One receiver for the whole run, so reassembly state and stale/duplicate
  // logic are fuzzed across inputs, not only the parser.
  static i2x::payload::PredictionReceiver receiver({.max_agents = 64, .max_fragment_bytes = 4096},
                                                   [](const i2x::payload::ReceivedCycle&) {});
  static int64_t now_ns = 0;
  now_ns += 50'000'000;
  receiver.accept({data, size}, now_ns);
  return 0;
}
