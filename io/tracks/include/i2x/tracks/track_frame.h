// The track list one perception frame holds, as every track source (CSV
// replay, UDP feed) produces it for the runtime's track table.
#pragma once

#include <array>
#include <cstdint>

#include "i2x/payload/prediction_encoder.h"

namespace i2x::tracks {

using payload::AgentType;

inline constexpr int kMaxTracksPerFrame = 512;

struct Track {
  uint32_t id = 0;
  AgentType type = AgentType::kUnknown;
  float x = 0.0f, y = 0.0f, z = 0.0f;  // metres, map frame
  float length = 0.0f, width = 0.0f, height = 0.0f;
  float theta = 0.0f;  // heading, radians
  float v_x = 0.0f, v_y = 0.0f;
};

// Fixed capacity, so a frame can be decoded into in the cycle without the heap.
struct TrackFrame {
  double timestamp_s = 0.0;
  uint32_t sequence = 0;
  int num_tracks = 0;
  std::array<Track, kMaxTracksPerFrame> tracks{};
};

// Every value the runtime reads is finite.
bool track_is_finite(const Track& t);

// Frame times a source may hand on: 1970-01-01 to 2100-01-01. The runtime
// works in int64 nanoseconds (which end in 2262) and subtracts times of
// different sources; a time outside this range is corrupt, not a recording.
inline constexpr double kMaxTimestampS = 4'102'444'800.0;
bool timestamp_in_range(double seconds);

}  // namespace i2x::tracks
