// Replay of a V2X-Seq-schema tracks CSV
// (city,timestamp,id,type,sub_type,tag,x,y,z,length,width,height,theta,v_x,v_y,intersect_id),
// read whole at start-up and handed out one frame per timestamp.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "i2x/tracks/track_frame.h"

namespace i2x::tracks {

struct CsvCounters {
  uint64_t rows = 0;           // data rows read
  uint64_t bad_rows = 0;       // wrong column count or a field that is not a number
  uint64_t non_finite = 0;     // NaN or inf in a value: row dropped
  uint64_t duplicate_id = 0;   // an id twice at one timestamp: the later row dropped
  uint64_t unknown_type = 0;   // kept as AgentType::kUnknown
  uint64_t too_many = 0;       // beyond kMaxTracksPerFrame at one timestamp: dropped
  uint64_t bad_timestamp = 0;  // outside timestamp_in_range (e.g. 1e10): row dropped
};

// Maps V2X-Seq type and sub_type names (VEHICLE/CAR/VAN, BUS, TRUCK,
// MOTORCYCLIST, BICYCLE/CYCLIST/TRICYCLIST, PEDESTRIAN) to AgentType.
AgentType agent_type_from_names(const std::string& type, const std::string& sub_type);

class TracksCsvReplay {
 public:
  // Reads the file; false (with `error`) when it cannot be read or its header
  // is not the V2X-Seq tracks header. Bad rows are counted, not fatal.
  bool load(const std::string& path, std::string* error);

  size_t frame_count() const { return frames_.size(); }
  const TrackFrame& frame(size_t i) const { return *frames_[i]; }
  // The next frame in time order, or nullptr after the last (then rewind()).
  const TrackFrame* next();
  void rewind() { next_ = 0; }
  const CsvCounters& counters() const { return counters_; }

 private:
  std::vector<std::unique_ptr<TrackFrame>> frames_;
  size_t next_ = 0;
  CsvCounters counters_;
};

}  // namespace i2x::tracks
