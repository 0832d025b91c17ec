// The one UDP socket of io: payload fragments out, the track feed and the
// controller's TSCBM SPaT stream in. Opened at start-up; send() and receive()
// never block and never allocate, so they may run inside the cycle.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace i2x::io {

struct UdpCounters {
  uint64_t sent = 0;
  uint64_t send_failed = 0;  // e.g. the socket buffer was full
  uint64_t received = 0;
  uint64_t oversized = 0;  // larger than the receive buffer: dropped whole, never cut short
  uint64_t receive_failed = 0;
};

class UdpSocket {
 public:
  UdpSocket() = default;
  ~UdpSocket();
  UdpSocket(UdpSocket&& other) noexcept;
  UdpSocket& operator=(UdpSocket&& other) noexcept;
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  // Sends every datagram to host:port (IPv4 dotted address).
  bool open_sender(const std::string& host, uint16_t port, std::string* error);
  // Listens on host:port; port 0 picks a free port (see local_port()).
  bool open_receiver(const std::string& host, uint16_t port, std::string* error);
  bool is_open() const { return fd_ >= 0; }
  uint16_t local_port() const;

  bool send(std::span<const uint8_t> datagram);
  // Size of the next datagram, written to `buffer`; 0 when none is waiting.
  // Oversized datagrams in front of it are dropped and counted (at most
  // kMaxSkippedPerReceive per call, so a flood cannot hold the caller).
  size_t receive(std::span<uint8_t> buffer);
  // For programs outside the cycle: waits up to timeout_ms for a datagram.
  bool wait_readable(int timeout_ms) const;

  const UdpCounters& counters() const { return counters_; }

  static constexpr int kMaxSkippedPerReceive = 64;

 private:
  bool open(const std::string& host, uint16_t port, bool bind_here, std::string* error);

  int fd_ = -1;
  UdpCounters counters_;
};

}  // namespace i2x::io
