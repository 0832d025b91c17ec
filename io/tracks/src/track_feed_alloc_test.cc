// The track feed is decoded in the 10 Hz cycle: no heap after start-up.
#include <gtest/gtest.h>

#include <memory>

#include "i2x/testing/allocation_counter.h"
#include "i2x/tracks/track_feed.h"

namespace i2x::tracks {
namespace {

TEST(TrackFeedAllocations, EncodeAndDecodeAllocateNothingAfterConstruction) {
  auto in = std::make_unique<TrackFrame>();
  in->num_tracks = kMaxTracksPerFrame;
  for (int i = 0; i < in->num_tracks; ++i)
    in->tracks[static_cast<size_t>(i)].id = static_cast<uint32_t>(i);
  auto out = std::make_unique<TrackFrame>();
  TrackFeedEncoder encoder(1);
  TrackFeedDecoder decoder;
  long during = -1;
  int accepted = 0;
  {
    ::i2x::testing::CountAllocations window;
    for (uint32_t sequence = 1; sequence <= 10; ++sequence) {
      in->sequence = sequence;
      accepted += decoder.decode(encoder.encode(*in, sequence), out.get()) == FeedStatus::kAccepted;
    }
    during = static_cast<long>(window.count());
  }
  EXPECT_EQ(during, 0);
  EXPECT_EQ(accepted, 10);
  EXPECT_EQ(out->num_tracks, kMaxTracksPerFrame);
}

}  // namespace
}  // namespace i2x::tracks
