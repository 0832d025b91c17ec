// The one UDP socket of io: payload fragments out, the track feed and the
// controller's TSCBM SPaT stream in. Opened at start-up; send() and receive()
// never block and never allocate, so they may run inside the cycle.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "i2x/io/kernel_drops.h"

namespace i2x::io {

struct UdpCounters {
  uint64_t sent = 0;
  uint64_t send_failed = 0;  // e.g. the socket buffer was full
  uint64_t received = 0;
  uint64_t oversized = 0;  // larger than the receive buffer: dropped whole, never cut short
  uint64_t empty = 0;      // zero-length datagrams: no protocol of ours has one
  uint64_t receive_failed = 0;
  // Datagrams the kernel dropped before we read them (receive buffer full),
  // from SO_RXQ_OVFL: known when the next datagram after the drops is read.
  uint64_t kernel_dropped = 0;
};

// What one read() found.
enum class UdpRead : uint8_t {
  kDatagram,   // *size bytes (0 for an empty datagram) are in the buffer
  kNone,       // nothing waiting
  kOversized,  // one datagram larger than the buffer: dropped whole, counted
  kFailed,     // recv failed (counted)
};

// How long one cycle may spend emptying a socket: until it is empty or the
// budget has run out (the rest waits for the next cycle; what the kernel then
// drops is counted). max_reads bounds the loop even if the clock stands still.
struct DrainBudget {
  int64_t time_ns = 5'000'000;  // of a 100 ms cycle
  int max_reads = 100'000;
};

// The budget of one drain, started at construction (CLOCK_MONOTONIC).
class DrainTimer {
 public:
  explicit DrainTimer(const DrainBudget& budget);
  // True once `reads` reached max_reads or the time is up.
  bool expired(int reads) const;

 private:
  DrainBudget budget_;
  int64_t start_ns_;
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
  // For a poll(2) wait on several inputs; reading stays with read()/receive().
  int fd() const { return fd_; }
  uint16_t local_port() const;

  bool send(std::span<const uint8_t> datagram);
  // One recv at most (see UdpRead); never blocks. For loops that drain the
  // socket and must tell "nothing waiting" from an empty datagram.
  UdpRead read(std::span<uint8_t> buffer, size_t* size);
  // Size of the next datagram, written to `buffer`; 0 when none is waiting.
  // Oversized and empty datagrams in front of it are dropped and counted (at
  // most kMaxSkippedPerReceive per call, so a flood cannot hold the caller).
  size_t receive(std::span<uint8_t> buffer);
  // SO_RCVBUF (the kernel doubles it); for tests and start-up tuning.
  bool set_receive_buffer(int bytes);
  // For programs outside the cycle: waits up to timeout_ms for a datagram.
  bool wait_readable(int timeout_ms) const;

  const UdpCounters& counters() const { return counters_; }
  // Whether the kernel reports its drops (SO_RXQ_OVFL); false: kernel_dropped stays 0.
  bool counts_kernel_drops() const { return kernel_drops_.enabled(); }

  static constexpr int kMaxSkippedPerReceive = 64;
  static constexpr int kReceiveBufferBytes = 4 << 20;  // asked for by open_receiver

 private:
  bool open(const std::string& host, uint16_t port, bool bind_here, std::string* error);

  int fd_ = -1;
  KernelDropCounter kernel_drops_;
  UdpCounters counters_;
};

}  // namespace i2x::io
