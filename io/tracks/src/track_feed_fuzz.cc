// Feeds arbitrary bytes to the track-feed decoder; it must reject or accept,
// never crash, and never hand out a non-finite or duplicate track.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>

#include "i2x/tracks/track_feed.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static i2x::tracks::TrackFeedDecoder decoder;
  static auto frame = std::make_unique<i2x::tracks::TrackFrame>();
  if (decoder.decode({data, size}, frame.get()) == i2x::tracks::FeedStatus::kAccepted) {
    for (int i = 0; i < frame->num_tracks; ++i) {
      const auto& t = frame->tracks[static_cast<size_t>(i)];
      if (!i2x::tracks::track_is_finite(t)) std::abort();
      for (int j = 0; j < i; ++j) {
        if (frame->tracks[static_cast<size_t>(j)].id == t.id) std::abort();
      }
    }
  }
  return 0;
}
