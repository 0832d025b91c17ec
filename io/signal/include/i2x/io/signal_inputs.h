// The three controller inputs wired to a SignalTracker, one poll() per cycle.
// poll() drains what is waiting until the source is empty or its DrainBudget
// is spent (then the rest waits for the next cycle, and the poll is counted),
// decodes it and updates the tracker, stamping accepted groups with the
// caller's monotonic now: the newest message read wins. No heap, no blocking.
// Opening and reopening devices happens outside the cycle.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include "i2x/io/can_frame.h"
#include "i2x/io/can_log_time_input.h"
#include "i2x/io/serial_port.h"
#include "i2x/io/serial_protocol.h"
#include "i2x/io/signal_can_codec.h"
#include "i2x/io/signal_tracker.h"
#include "i2x/io/tscbm.h"
#include "i2x/io/udp_socket.h"

namespace i2x::io {

struct PollResult {
  int items = 0;             // frames, serial frames or datagrams taken in
  int groups = 0;            // group states handed to the tracker
  bool failed = false;       // the source broke (socket error, hang-up)
  bool over_budget = false;  // the budget ran out with input still waiting
};

class CanSignalInput {
 public:
  // All referenced objects must outlive the input.
  CanSignalInput(CanFrameSource& source, SignalCanCodec& codec, SignalTracker& tracker,
                 DrainBudget budget = {})
      : source_(source), codec_(codec), tracker_(tracker), budget_(budget) {}
  PollResult poll(int64_t now_ns);
  const CanFeedCounters& counters() const { return counters_; }
  uint64_t polls_over_budget() const { return polls_over_budget_; }

 private:
  CanFrameSource& source_;
  SignalCanCodec& codec_;
  SignalTracker& tracker_;
  DrainBudget budget_;
  CanFeedCounters counters_;
  uint64_t polls_over_budget_ = 0;
};

class SerialSignalInput {
 public:
  SerialSignalInput(const SignalCanCodec& codec, SignalTracker& tracker)
      : codec_(codec), tracker_(tracker) {}
  // Outside the cycle: (re)open the line. A frame cut by the reconnect is counted.
  bool connect(const SerialPortConfig& config, std::string* error);
  bool connected() const { return port_.has_value(); }
  PollResult poll(int64_t now_ns);  // on hang-up: disconnects; call connect() again
  const SerialFramer& framer() const { return framer_; }

 private:
  void disconnect(int64_t now_ns);
  void take(std::span<const uint8_t> payload, int64_t now_ns, PollResult* result);

  const SignalCanCodec& codec_;
  SignalTracker& tracker_;
  std::optional<SerialPort> port_;
  SerialFramer framer_;
  std::array<uint8_t, 512> read_buffer_{};
  std::array<SignalGroupState, kMaxSignalGroups> groups_{};
};

class TscbmSignalInput {
 public:
  TscbmSignalInput(UdpSocket& receiver, TscbmDecoder& decoder, SignalTracker& tracker,
                   DrainBudget budget = {})
      : receiver_(receiver), decoder_(decoder), tracker_(tracker), budget_(budget) {}
  // Every datagram waiting is decoded in arrival order (an empty or bad one is
  // counted by the decoder and skipped), so the newest valid blob wins.
  PollResult poll(int64_t now_ns);
  uint64_t polls_over_budget() const { return polls_over_budget_; }

 private:
  UdpSocket& receiver_;
  TscbmDecoder& decoder_;
  SignalTracker& tracker_;
  DrainBudget budget_;
  uint64_t polls_over_budget_ = 0;
  std::array<uint8_t, 512> datagram_{};  // a TSCBM is 245 bytes at most
  std::array<SignalGroupState, kMaxSignalGroups> groups_{};
};

}  // namespace i2x::io
