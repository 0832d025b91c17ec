// Datagram transport for payload fragments (and the track feed). Sockets are
// opened at start-up; send() and receive() never block.
#pragma once

#include <cstdint>
#include <span>
#include <string>

namespace i2x::payload {

class CaptureWriter;

struct UdpCounters {
  uint64_t sent = 0;
  uint64_t send_failed = 0;  // e.g. the socket buffer was full
  uint64_t received = 0;
  uint64_t truncated = 0;  // datagram larger than the receive buffer: dropped
  uint64_t receive_failed = 0;
};

class UdpSocket {
 public:
  UdpSocket() = default;
  ~UdpSocket();
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  // Sends every datagram to host:port (IPv4 dotted address).
  bool open_sender(const std::string& host, uint16_t port, std::string* error);
  // Listens on host:port; port 0 picks a free port (see local_port()).
  bool open_receiver(const std::string& host, uint16_t port, std::string* error);
  uint16_t local_port() const;

  // Every sent or received datagram is also appended to the capture, if set.
  void set_capture(CaptureWriter* capture) { capture_ = capture; }

  bool send(std::span<const uint8_t> datagram);
  // Size of the datagram written to `buffer`, or 0 when none is waiting or it
  // was dropped (truncated, error; see counters()).
  size_t receive(std::span<uint8_t> buffer);
  // For programs outside the cycle: waits up to timeout_ms for a datagram.
  bool wait_readable(int timeout_ms) const;

  const UdpCounters& counters() const { return counters_; }

 private:
  int fd_ = -1;
  CaptureWriter* capture_ = nullptr;
  UdpCounters counters_;
};

}  // namespace i2x::payload
