// The UDP track feed (io/tracks/tracks.fbs): what a roadside perception stack
// sends every frame. The encoder serves the sender side and tests; the decoder
// verifies every datagram and drops bad tracks one by one, counted by cause.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>

#include "i2x/io/udp_socket.h"
#include "i2x/tracks/track_frame.h"

namespace i2x::tracks {

enum class FeedStatus : uint8_t {
  kAccepted = 0,  // possibly with some tracks dropped (see FeedCounters)
  kTooShort,
  kOversized,
  kBadIdentifier,
  kVerifyFailed,
  kStale,    // sequence not newer than the last accepted frame
  kBadTime,  // time_ms outside timestamp_in_range
};
inline constexpr int kFeedStatusCount = 7;
const char* feed_status_name(FeedStatus status);

struct FeedCounters {
  std::array<uint64_t, kFeedStatusCount> frames{};  // by FeedStatus
  uint64_t tracks_accepted = 0;
  uint64_t tracks_non_finite = 0;
  uint64_t tracks_duplicate_id = 0;
  uint64_t tracks_bad_type = 0;  // kept as kUnknown
  uint64_t tracks_too_many = 0;  // beyond kMaxTracksPerFrame
};

class TrackFeedEncoder {
 public:
  explicit TrackFeedEncoder(uint32_t sensor_id);
  ~TrackFeedEncoder();
  // The datagram stays valid until the next encode(). Buffers are sized for
  // kMaxTracksPerFrame in the constructor; encode() allocates nothing.
  std::span<const uint8_t> encode(const TrackFrame& frame, uint64_t time_ms);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class TrackFeedDecoder {
 public:
  static constexpr size_t kMaxDatagram = 65000;
  // Decodes into `out` (timestamp_s from time_ms). Allocates nothing.
  FeedStatus decode(std::span<const uint8_t> bytes, TrackFrame* out);
  const FeedCounters& counters() const { return counters_; }

 private:
  bool have_sequence_ = false;
  uint32_t last_sequence_ = 0;
  FeedCounters counters_;
};

// The feed as the cycle reads it: every datagram waiting is decoded in
// arrival order until the socket is empty or the budget is spent (an empty,
// malformed or stale one is counted and skipped, never ends the read), and
// the newest accepted frame is the tick's.
class TrackFeedReceiver {
 public:
  // `socket` must outlive the receiver. Buffers are allocated here.
  explicit TrackFeedReceiver(io::UdpSocket& socket, io::DrainBudget budget = {});
  ~TrackFeedReceiver();
  // The newest frame accepted in this call, or nullptr; valid until the next call.
  const TrackFrame* poll();

  const TrackFeedDecoder& decoder() const { return decoder_; }
  const io::UdpSocket& socket() const { return socket_; }
  uint64_t polls_over_budget() const { return polls_over_budget_; }

 private:
  io::UdpSocket& socket_;
  io::DrainBudget budget_;
  TrackFeedDecoder decoder_;
  std::unique_ptr<uint8_t[]> datagram_;
  std::unique_ptr<TrackFrame> newest_, scratch_;
  uint64_t polls_over_budget_ = 0;
};

}  // namespace i2x::tracks
