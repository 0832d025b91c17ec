#include "i2x/testing/udp_receive.h"

namespace i2x::testing {

std::vector<std::vector<uint8_t>> receive_some(io::UdpSocket& rx, size_t want,
                                               size_t buffer_bytes) {
  std::vector<std::vector<uint8_t>> got;
  std::vector<uint8_t> buffer(buffer_bytes);
  for (int wait = 0; wait < 40 && got.size() < want; ++wait) {
    if (!rx.wait_readable(50)) continue;
    while (const size_t n = rx.receive(buffer))
      got.emplace_back(buffer.begin(), buffer.begin() + n);
  }
  return got;
}

}  // namespace i2x::testing
