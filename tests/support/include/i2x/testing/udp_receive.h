// Receiving datagrams in tests that send over a real loopback socket.
// Link `i2x_udp_receive`.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "i2x/io/udp_socket.h"

namespace i2x::testing {

// Receives until `want` datagrams arrived or 2 s passed, each into a buffer of
// `buffer_bytes`; returns what arrived, in order.
std::vector<std::vector<uint8_t>> receive_some(io::UdpSocket& rx, size_t want, size_t buffer_bytes);

}  // namespace i2x::testing
