#include "i2x/tracks/track_feed.h"

#include <gtest/gtest.h>

#include <chrono>
#include <limits>
#include <memory>
#include <thread>
#include <vector>

#include "i2x/io/udp_socket.h"
#include "tracks_generated.h"

namespace i2x::tracks {
namespace {

std::unique_ptr<TrackFrame> example_frame(uint32_t sequence, int n) {
  auto f = std::make_unique<TrackFrame>();
  f->sequence = sequence;
  f->num_tracks = n;
  for (int i = 0; i < n; ++i) {
    Track& t = f->tracks[static_cast<size_t>(i)];
    t.id = 100 + static_cast<uint32_t>(i);
    t.type = i % 3 == 0 ? AgentType::kPedestrian : AgentType::kCar;
    t.x = 1.5f * static_cast<float>(i);
    t.y = -2.0f;
    t.length = 4.5f;
    t.width = 1.8f;
    t.theta = 0.3f;
    t.v_x = 7.0f;
  }
  return f;
}

TEST(TrackFeed, RoundTripKeepsEveryField) {
  TrackFeedEncoder encoder(3);
  TrackFeedDecoder decoder;
  const auto in = example_frame(1, 20);
  const auto bytes = encoder.encode(*in, 1'700'000'000'123ull);
  auto out = std::make_unique<TrackFrame>();
  ASSERT_EQ(decoder.decode(bytes, out.get()), FeedStatus::kAccepted);
  EXPECT_EQ(out->sequence, 1u);
  EXPECT_DOUBLE_EQ(out->timestamp_s, 1'700'000'000.123);
  ASSERT_EQ(out->num_tracks, 20);
  for (int i = 0; i < 20; ++i) {
    const Track& a = in->tracks[static_cast<size_t>(i)];
    const Track& b = out->tracks[static_cast<size_t>(i)];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.type, b.type);
    EXPECT_EQ(a.x, b.x);
    EXPECT_EQ(a.theta, b.theta);
    EXPECT_EQ(a.v_x, b.v_x);
    EXPECT_EQ(a.length, b.length);
  }
  EXPECT_EQ(decoder.counters().tracks_accepted, 20u);
}

TEST(TrackFeed, NonFiniteAndDuplicateTracksAreDroppedOthersKept) {
  auto in = example_frame(1, 6);
  in->tracks[1].x = std::numeric_limits<float>::quiet_NaN();
  in->tracks[2].v_y = std::numeric_limits<float>::infinity();
  in->tracks[4].id = in->tracks[3].id;
  in->tracks[5].type = static_cast<AgentType>(200);
  TrackFeedEncoder encoder(3);
  TrackFeedDecoder decoder;
  auto out = std::make_unique<TrackFrame>();
  ASSERT_EQ(decoder.decode(encoder.encode(*in, 0), out.get()), FeedStatus::kAccepted);
  ASSERT_EQ(out->num_tracks, 3);  // tracks 0, 3 and 5
  EXPECT_EQ(out->tracks[0].id, in->tracks[0].id);
  EXPECT_EQ(out->tracks[1].id, in->tracks[3].id);
  EXPECT_EQ(out->tracks[1].x, in->tracks[3].x);  // the first of the duplicates
  EXPECT_EQ(out->tracks[2].type, AgentType::kUnknown);
  const FeedCounters& c = decoder.counters();
  EXPECT_EQ(c.tracks_non_finite, 2u);
  EXPECT_EQ(c.tracks_duplicate_id, 1u);
  EXPECT_EQ(c.tracks_bad_type, 1u);
  EXPECT_EQ(c.tracks_accepted, 3u);
}

TEST(TrackFeed, BadDatagramsAreRejectedByCause) {
  TrackFeedEncoder encoder(3);
  TrackFeedDecoder decoder;
  auto out = std::make_unique<TrackFrame>();
  const auto good = encoder.encode(*example_frame(5, 4), 0);
  const std::vector<uint8_t> bytes(good.begin(), good.end());
  std::vector<uint8_t> truncated(bytes.begin(),
                                 bytes.begin() + static_cast<long>(bytes.size() / 2));
  EXPECT_EQ(decoder.decode(truncated, out.get()), FeedStatus::kVerifyFailed);
  EXPECT_EQ(decoder.decode(std::vector<uint8_t>(3, 0), out.get()), FeedStatus::kTooShort);
  std::vector<uint8_t> wrong = bytes;
  wrong[5] = 'Z';
  EXPECT_EQ(decoder.decode(wrong, out.get()), FeedStatus::kBadIdentifier);
  EXPECT_EQ(decoder.decode(std::vector<uint8_t>(TrackFeedDecoder::kMaxDatagram + 1, 0), out.get()),
            FeedStatus::kOversized);
  EXPECT_EQ(decoder.decode(bytes, out.get()), FeedStatus::kAccepted);
  EXPECT_EQ(decoder.decode(bytes, out.get()), FeedStatus::kStale);  // same sequence again
  const auto older = encoder.encode(*example_frame(4, 4), 0);
  EXPECT_EQ(decoder.decode(older, out.get()), FeedStatus::kStale);
  const auto newer = encoder.encode(*example_frame(6, 4), 0);
  EXPECT_EQ(decoder.decode(newer, out.get()), FeedStatus::kAccepted);
  const FeedCounters& c = decoder.counters();
  EXPECT_EQ(c.frames[static_cast<size_t>(FeedStatus::kStale)], 2u);
  EXPECT_EQ(c.frames[static_cast<size_t>(FeedStatus::kAccepted)], 2u);
  EXPECT_EQ(c.frames[static_cast<size_t>(FeedStatus::kVerifyFailed)], 1u);
}

TEST(TrackFeed, FullFrameCrossesLoopbackUdp) {
  std::string error;
  io::UdpSocket rx;
  ASSERT_TRUE(rx.open_receiver("127.0.0.1", 0, &error)) << error;
  io::UdpSocket tx;
  ASSERT_TRUE(tx.open_sender("127.0.0.1", rx.local_port(), &error)) << error;
  TrackFeedEncoder encoder(1);
  const auto in = example_frame(9, kMaxTracksPerFrame);
  ASSERT_TRUE(tx.send(encoder.encode(*in, 42)));
  std::vector<uint8_t> buffer(TrackFeedDecoder::kMaxDatagram);
  size_t n = 0;
  for (int wait = 0; wait < 40 && n == 0; ++wait) {
    if (rx.wait_readable(50)) n = rx.receive(buffer);
  }
  ASSERT_GT(n, 0u);
  TrackFeedDecoder decoder;
  auto out = std::make_unique<TrackFrame>();
  ASSERT_EQ(decoder.decode({buffer.data(), n}, out.get()), FeedStatus::kAccepted);
  EXPECT_EQ(out->num_tracks, kMaxTracksPerFrame);
}

TEST(TrackFeed, ATimeOutsideTheRangeIsRejectedAndDoesNotMoveTheSequence) {
  TrackFeedEncoder encoder(3);
  TrackFeedDecoder decoder;
  auto out = std::make_unique<TrackFrame>();
  // 1e10 s: beyond what the cycle's int64 nanoseconds hold.
  EXPECT_EQ(decoder.decode(encoder.encode(*example_frame(7, 2), 10'000'000'000'000ull), out.get()),
            FeedStatus::kBadTime);
  EXPECT_EQ(decoder.decode(encoder.encode(*example_frame(5, 2), 1'700'000'000'000ull), out.get()),
            FeedStatus::kAccepted);
  EXPECT_EQ(decoder.counters().frames[static_cast<size_t>(FeedStatus::kBadTime)], 1u);
  EXPECT_STREQ(feed_status_name(FeedStatus::kBadTime), "bad_time");
}

// A sender that is not our encoder may put more tracks in a frame than it holds.
TEST(TrackFeed, TracksBeyondTheFrameCapacityAreCounted) {
  flatbuffers::FlatBufferBuilder builder;
  std::vector<fb::Track> tracks;
  for (uint32_t id = 1; id <= kMaxTracksPerFrame + 40; ++id) {
    tracks.emplace_back(id, 1, 1.0f, 2.0f, 0.0f, 4.5f, 1.8f, 1.5f, 0.0f, 3.0f, 0.0f);
  }
  builder.Finish(fb::CreateTrackFrame(builder, 1, 1, 1'700'000'000'000ull,
                                      builder.CreateVectorOfStructs(tracks)),
                 fb::TrackFrameIdentifier());
  TrackFeedDecoder decoder;
  auto out = std::make_unique<TrackFrame>();
  ASSERT_EQ(decoder.decode({builder.GetBufferPointer(), builder.GetSize()}, out.get()),
            FeedStatus::kAccepted);
  EXPECT_EQ(out->num_tracks, kMaxTracksPerFrame);
  EXPECT_EQ(decoder.counters().tracks_too_many, 40u);
}

struct FeedLink {
  io::UdpSocket rx, tx;
  FeedLink() {
    std::string error;
    EXPECT_TRUE(rx.open_receiver("127.0.0.1", 0, &error)) << error;
    EXPECT_TRUE(tx.open_sender("127.0.0.1", rx.local_port(), &error)) << error;
  }
  // Loopback delivers after send() returns: wait until the queue is in.
  void settle() {
    EXPECT_TRUE(rx.wait_readable(2000));
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
  }
};

// Issue 18: an empty datagram ended the tick's read, and at most 16 were read
// per tick, so a few empty or garbage datagrams hid the valid frames.
TEST(TrackFeedReceiver, EmptyAndGarbageDatagramsDoNotHideTheNewestFrame) {
  FeedLink link;
  TrackFeedReceiver receiver(link.rx);
  TrackFeedEncoder encoder(1);
  ASSERT_TRUE(link.tx.send(encoder.encode(*example_frame(1, 3), 1'700'000'000'000ull)));
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(link.tx.send(std::vector<uint8_t>{}));
  for (int i = 0; i < 40; ++i) ASSERT_TRUE(link.tx.send(std::vector<uint8_t>(64, 0xAB)));
  ASSERT_TRUE(link.tx.send(encoder.encode(*example_frame(2, 5), 1'700'000'000'100ull)));
  link.settle();
  const TrackFrame* f = receiver.poll();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->sequence, 2u);  // the newest
  EXPECT_EQ(f->num_tracks, 5);
  const FeedCounters& c = receiver.decoder().counters();
  EXPECT_EQ(c.frames[static_cast<size_t>(FeedStatus::kTooShort)], 10u);
  EXPECT_EQ(c.frames[static_cast<size_t>(FeedStatus::kBadIdentifier)], 40u);
  EXPECT_EQ(c.frames[static_cast<size_t>(FeedStatus::kAccepted)], 2u);
  EXPECT_EQ(receiver.poll(), nullptr);  // nothing new: no frame, not the old one again
  EXPECT_EQ(receiver.polls_over_budget(), 0u);
}

TEST(TrackFeedReceiver, APollOutOfBudgetIsCountedAndTheRestComesNextTick) {
  FeedLink link;
  TrackFeedReceiver receiver(link.rx, {.time_ns = 60'000'000'000, .max_reads = 2});
  TrackFeedEncoder encoder(1);
  for (uint32_t s = 1; s <= 3; ++s) {
    ASSERT_TRUE(link.tx.send(encoder.encode(*example_frame(s, 1), 1'700'000'000'000ull + s)));
  }
  link.settle();
  const TrackFrame* first = receiver.poll();
  ASSERT_NE(first, nullptr);
  EXPECT_EQ(first->sequence, 2u);
  EXPECT_EQ(receiver.polls_over_budget(), 1u);
  const TrackFrame* second = receiver.poll();
  ASSERT_NE(second, nullptr);
  EXPECT_EQ(second->sequence, 3u);
}

}  // namespace
}  // namespace i2x::tracks
