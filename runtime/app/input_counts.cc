// i2x-rsu: the inputs' counts as one list (input_counts.h).
#include "input_counts.h"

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

void count_replay_inputs(const io::CanLogTimeInput& signals,
                         const io::CandumpReplaySource& can_source, const tracks::CsvCounters& csv,
                         InputTally* out) {
  out->clear();
  count_codec(signals.codec(), &out->rejected);
  for (int e = 0; e < static_cast<int>(io::CandumpError::kCount); ++e) {
    const auto cause = static_cast<io::CandumpError>(e);
    out->rejected.add("log_", io::to_string(cause), can_source.count(cause));
  }
  out->rejected.add("csv_", "bad_rows", csv.bad_rows);
  out->rejected.add("csv_", "non_finite", csv.non_finite);
  out->rejected.add("csv_", "duplicate_id", csv.duplicate_id);
  out->rejected.add("csv_", "unknown_type", csv.unknown_type);
  const io::CanFeedCounters& c = signals.counters();
  out->signal.add("", "can_frames", c.frames);
  out->signal.add("", "group_updates", c.group_updates);
  out->signal.add("", "heartbeats", c.heartbeats);
}

}  // namespace i2x::rsu_app
