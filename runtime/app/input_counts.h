// What a mode's inputs counted (frames accepted, rejected per cause), as a
// fixed list of counts named by static strings: the cycle thread fills it
// every cycle for the HTTP endpoint without allocating, and the end-of-run
// summary's `inputs` JSON is made from the same list, so the two always agree.
// Internal to i2x-rsu.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <span>
#include <string>

#include "i2x/io/can_log_time_input.h"
#include "i2x/io/candump.h"
#include "i2x/io/udp_socket.h"
#include "i2x/tracks/tracks_csv.h"

namespace i2x::rsu_app {

// One count; its key is prefix + name (e.g. "log_" + "bad_line").
struct InputCount {
  const char* prefix = "";
  const char* name = "";
  uint64_t n = 0;
  std::string key() const { return std::string(prefix) + name; }
};

class InputCounts {
 public:
  static constexpr size_t kCapacity = 64;
  void clear() { size_ = 0; }
  // Beyond kCapacity a count is not kept: a list this long is a programming
  // error, caught by the test that compares /metrics with the summary.
  void add(const char* prefix, const char* name, uint64_t n) {
    if (size_ < kCapacity) items_[size_++] = {prefix, name, n};
  }
  // Adds each of `other`'s counts to the count of the same key (appended when
  // new): the passes of a looped replay summed. No allocation.
  void add_from(const InputCounts& other);
  std::span<const InputCount> items() const { return {items_.data(), size_}; }
  nlohmann::json json() const;

 private:
  std::array<InputCount, kCapacity> items_{};
  size_t size_ = 0;
};

// Everything a mode's inputs counted, as the summary's `inputs` keeps it:
// `rejected` (inputs.rejected), `signal` (inputs.signal) and `feed`
// (top-level counts such as perception_frames).
struct InputTally {
  InputCounts rejected;
  InputCounts signal;
  InputCounts feed;
  void clear() {
    rejected.clear();
    signal.clear();
    feed.clear();
  }
};

// The codec's rejected frames by cause.
void count_codec(const io::SignalCanCodec& codec, InputCounts* out);
// A tracks CSV's dropped rows by cause (csv_*).
void count_csv(const tracks::CsvCounters& c, InputCounts* out);
// A UDP socket's drops (prefix: "feed_socket_", "tscbm_socket_").
void count_udp(const char* prefix, const io::UdpCounters& c, InputCounts* out);
// A controller log through its decoder: rejected frames (codec, log_*) and the
// signal counts (can_frames, group_updates, heartbeats). Adds to `out`.
void count_can_log(const io::CanLogTimeInput& signals, const io::CandumpReplaySource& can_source,
                   InputTally* out);

}  // namespace i2x::rsu_app
