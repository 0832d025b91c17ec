#include "i2x/tracks/track_frame.h"

#include <cmath>

namespace i2x::tracks {

bool track_is_finite(const Track& t) {
  for (const float v : {t.x, t.y, t.z, t.length, t.width, t.height, t.theta, t.v_x, t.v_y}) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

bool timestamp_in_range(double seconds) { return seconds >= 0.0 && seconds <= kMaxTimestampS; }

}  // namespace i2x::tracks
