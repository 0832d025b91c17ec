// i2x-rsu: the inputs' counts as one list (input_counts.h).
#include "input_counts.h"

#include <cstring>

namespace i2x::rsu_app {

nlohmann::json InputCounts::json() const {
  nlohmann::json j = nlohmann::json::object();
  for (const InputCount& c : items()) j[c.key()] = c.n;
  return j;
}

void count_codec(const io::SignalCanCodec& codec, InputCounts* out) {
  for (int e = 0; e < static_cast<int>(io::CanError::kCount); ++e) {
    const auto cause = static_cast<io::CanError>(e);
    out->add("", io::to_string(cause), codec.count(cause));
  }
}

void InputCounts::add_from(const InputCounts& other) {
  for (const InputCount& c : other.items()) {
    bool found = false;
    for (size_t i = 0; i < size_ && !found; ++i) {
      InputCount& mine = items_[i];
      if (std::strcmp(mine.prefix, c.prefix) == 0 && std::strcmp(mine.name, c.name) == 0) {
        mine.n += c.n;
        found = true;
      }
    }
    if (!found) add(c.prefix, c.name, c.n);
  }
}

void count_csv(const tracks::CsvCounters& c, InputCounts* out) {
  out->add("csv_", "bad_rows", c.bad_rows);
  out->add("csv_", "non_finite", c.non_finite);
  out->add("csv_", "duplicate_id", c.duplicate_id);
  out->add("csv_", "unknown_type", c.unknown_type);
  out->add("csv_", "too_many", c.too_many);
  out->add("csv_", "bad_timestamp", c.bad_timestamp);
}

void count_udp(const char* prefix, const io::UdpCounters& c, InputCounts* out) {
  out->add(prefix, "oversized", c.oversized);
  out->add(prefix, "empty", c.empty);
  out->add(prefix, "receive_failed", c.receive_failed);
  out->add(prefix, "kernel_dropped", c.kernel_dropped);
}

void count_can_log(const io::CanLogTimeInput& signals, const io::CandumpReplaySource& can_source,
                   InputTally* out) {
  count_codec(signals.codec(), &out->rejected);
  for (int e = 0; e < static_cast<int>(io::CandumpError::kCount); ++e) {
    const auto cause = static_cast<io::CandumpError>(e);
    out->rejected.add("log_", io::to_string(cause), can_source.count(cause));
  }
  const io::CanFeedCounters& c = signals.counters();
  out->rejected.add("log_", "time_backwards", c.time_backwards);
  out->rejected.add("log_", "time_jumps", c.time_jumps);
  out->rejected.add("log_", "polls_over_budget", c.polls_over_budget);
  out->signal.add("", "can_frames", c.frames);
  out->signal.add("", "group_updates", c.group_updates);
  out->signal.add("", "heartbeats", c.heartbeats);
}

}  // namespace i2x::rsu_app
