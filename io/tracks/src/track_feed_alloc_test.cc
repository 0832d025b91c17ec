// The track feed is decoded in the 10 Hz cycle: no heap after start-up.
#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <thread>
#include <vector>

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

TEST(TrackFeedAllocations, TheReceiversPollAllocatesNothing) {
  std::string error;
  io::UdpSocket rx, tx;
  ASSERT_TRUE(rx.open_receiver("127.0.0.1", 0, &error)) << error;
  ASSERT_TRUE(tx.open_sender("127.0.0.1", rx.local_port(), &error)) << error;
  TrackFeedReceiver receiver(rx);
  auto in = std::make_unique<TrackFrame>();
  in->num_tracks = 50;
  TrackFeedEncoder encoder(1);
  for (uint32_t sequence = 1; sequence <= 5; ++sequence) {
    in->sequence = sequence;
    ASSERT_TRUE(tx.send(encoder.encode(*in, sequence)));
    ASSERT_TRUE(tx.send(std::vector<uint8_t>(40, 1)));  // garbage beside it
  }
  ASSERT_TRUE(rx.wait_readable(2000));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  long during = -1;
  const TrackFrame* got = nullptr;
  {
    ::i2x::testing::CountAllocations window;
    got = receiver.poll();
    during = static_cast<long>(window.count());
  }
  EXPECT_EQ(during, 0);
  ASSERT_NE(got, nullptr);
  EXPECT_EQ(got->sequence, 5u);
}

}  // namespace
}  // namespace i2x::tracks
