// Replay of a V2X-Seq-schema tracks CSV
// (city,timestamp,id,type,sub_type,tag,x,y,z,length,width,height,theta,v_x,v_y,intersect_id),
// read whole at start-up and handed out one frame per timestamp.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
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

// One frame of the recording as it is stored: its time, its sequence number
// (the frame's index) and exactly its tracks.
struct CsvFrameView {
  double timestamp_s = 0.0;
  uint32_t sequence = 0;
  std::span<const Track> tracks;
};

// The recording is held compactly: every accepted row once (44 bytes a
// track) plus one index entry per frame, not a fixed-capacity TrackFrame
// (22.5 kB) per timestamp, which made the 60 s demo recording 13.5 MB of
// the process. A cycle gets a full TrackFrame by copy_frame() into a frame
// the caller owns (no allocation) or next() (one frame held here).
class TracksCsvReplay {
 public:
  // Reads the file; false (with `error`) when it cannot be read or its header
  // is not the V2X-Seq tracks header. Bad rows are counted, not fatal.
  bool load(const std::string& path, std::string* error);

  size_t frame_count() const { return frames_.size(); }
  // Frame i's view; valid until the next load().
  CsvFrameView frame(size_t i) const;
  // Frame i into `out`: its time, sequence and tracks; the tracks beyond its
  // count that `out` held before are reset to Track{} (a fresh frame's).
  void copy_frame(size_t i, TrackFrame* out) const;
  // The next frame in time order, or nullptr after the last (then rewind()).
  // Points to one frame held here: valid until the next call.
  const TrackFrame* next();
  void rewind() { next_ = 0; }
  const CsvCounters& counters() const { return counters_; }

 private:
  struct FrameIndex {
    double timestamp_s = 0.0;
    uint32_t first = 0;  // into tracks_
    uint32_t count = 0;
  };
  std::vector<Track> tracks_;  // every frame's tracks, frame after frame
  std::vector<FrameIndex> frames_;
  std::unique_ptr<TrackFrame> current_;  // next()'s frame, allocated by load()
  size_t next_ = 0;
  CsvCounters counters_;
};

}  // namespace i2x::tracks
