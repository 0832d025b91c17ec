#include "i2x/tracks/track_feed.h"

#include <algorithm>

#include "fixed_arena_allocator.h"
#include "tracks_generated.h"

namespace i2x::tracks {
namespace {

constexpr size_t kMinBytes = 8;
constexpr size_t kArenaBytes = kMaxTracksPerFrame * sizeof(fb::Track) + 1024;

}  // namespace

const char* feed_status_name(FeedStatus status) {
  static constexpr std::array<const char*, kFeedStatusCount> kNames{
      "accepted", "too_short", "oversized", "bad_identifier", "verify_failed", "stale", "bad_time"};
  const auto i = static_cast<size_t>(status);
  return i < kNames.size() ? kNames[i] : "unknown";
}

struct TrackFeedEncoder::Impl {
  uint32_t sensor_id;
  payload::detail::FixedArenaAllocator arena{kArenaBytes};
  flatbuffers::FlatBufferBuilder builder{kArenaBytes, &arena, false};
  std::array<fb::Track, kMaxTracksPerFrame> tracks{};
};

TrackFeedEncoder::TrackFeedEncoder(uint32_t sensor_id) : impl_(std::make_unique<Impl>()) {
  impl_->sensor_id = sensor_id;
}
TrackFeedEncoder::~TrackFeedEncoder() = default;

std::span<const uint8_t> TrackFeedEncoder::encode(const TrackFrame& frame, uint64_t time_ms) {
  Impl& s = *impl_;
  const int n = std::clamp(frame.num_tracks, 0, kMaxTracksPerFrame);
  for (int i = 0; i < n; ++i) {
    const Track& t = frame.tracks[static_cast<size_t>(i)];
    s.tracks[static_cast<size_t>(i)] =
        fb::Track(t.id, static_cast<uint8_t>(t.type), t.x, t.y, t.z, t.length, t.width, t.height,
                  t.theta, t.v_x, t.v_y);
  }
  s.builder.Clear();
  const auto tracks = s.builder.CreateVectorOfStructs(s.tracks.data(), static_cast<size_t>(n));
  s.builder.Finish(fb::CreateTrackFrame(s.builder, s.sensor_id, frame.sequence, time_ms, tracks),
                   fb::TrackFrameIdentifier());
  return {s.builder.GetBufferPointer(), s.builder.GetSize()};
}

FeedStatus TrackFeedDecoder::decode(std::span<const uint8_t> bytes, TrackFrame* out) {
  const auto finish = [this](FeedStatus s) {
    ++counters_.frames[static_cast<size_t>(s)];
    return s;
  };
  if (bytes.size() < kMinBytes) return finish(FeedStatus::kTooShort);
  if (bytes.size() > kMaxDatagram) return finish(FeedStatus::kOversized);
  if (!flatbuffers::BufferHasIdentifier(bytes.data(), fb::TrackFrameIdentifier())) {
    return finish(FeedStatus::kBadIdentifier);
  }
  flatbuffers::Verifier verifier(bytes.data(), bytes.size());
  if (!fb::VerifyTrackFrameBuffer(verifier)) return finish(FeedStatus::kVerifyFailed);
  const fb::TrackFrame* f = fb::GetTrackFrame(bytes.data());
  // Before the sequence check: a corrupt time must not move the newest sequence.
  if (!timestamp_in_range(static_cast<double>(f->time_ms()) / 1000.0)) {
    return finish(FeedStatus::kBadTime);
  }
  if (have_sequence_ && static_cast<int32_t>(f->sequence() - last_sequence_) <= 0) {
    return finish(FeedStatus::kStale);
  }
  have_sequence_ = true;
  last_sequence_ = f->sequence();
  out->timestamp_s = static_cast<double>(f->time_ms()) / 1000.0;
  out->sequence = f->sequence();
  out->num_tracks = 0;
  if (f->tracks() != nullptr) {
    for (const fb::Track* in : *f->tracks()) {
      Track t;
      t.id = in->id();
      t.type = static_cast<AgentType>(in->type());
      if (in->type() > static_cast<uint8_t>(AgentType::kPedestrian)) {
        ++counters_.tracks_bad_type;
        t.type = AgentType::kUnknown;
      }
      t.x = in->x();
      t.y = in->y();
      t.z = in->z();
      t.length = in->length();
      t.width = in->width();
      t.height = in->height();
      t.theta = in->theta();
      t.v_x = in->v_x();
      t.v_y = in->v_y();
      if (!track_is_finite(t)) {
        ++counters_.tracks_non_finite;
        continue;
      }
      const auto end = out->tracks.begin() + out->num_tracks;
      if (std::any_of(out->tracks.begin(), end, [&t](const Track& o) { return o.id == t.id; })) {
        ++counters_.tracks_duplicate_id;
        continue;
      }
      if (out->num_tracks == kMaxTracksPerFrame) {
        ++counters_.tracks_too_many;
        continue;
      }
      out->tracks[static_cast<size_t>(out->num_tracks++)] = t;
      ++counters_.tracks_accepted;
    }
  }
  return finish(FeedStatus::kAccepted);
}

TrackFeedReceiver::TrackFeedReceiver(io::UdpSocket& socket, io::DrainBudget budget)
    : socket_(socket),
      budget_(budget),
      datagram_(std::make_unique<uint8_t[]>(TrackFeedDecoder::kMaxDatagram)),
      newest_(std::make_unique<TrackFrame>()),
      scratch_(std::make_unique<TrackFrame>()) {}

TrackFeedReceiver::~TrackFeedReceiver() = default;

const TrackFrame* TrackFeedReceiver::poll() {
  const std::span<uint8_t> buffer(datagram_.get(), TrackFeedDecoder::kMaxDatagram);
  bool got = false;
  const io::DrainTimer timer(budget_);
  for (int i = 0;; ++i) {
    if (timer.expired(i)) {
      ++polls_over_budget_;
      break;
    }
    size_t n = 0;
    const io::UdpRead read = socket_.read(buffer, &n);
    if (read == io::UdpRead::kNone || read == io::UdpRead::kFailed) break;
    if (read == io::UdpRead::kOversized) continue;  // counted by the socket
    // An empty datagram decodes as too_short: counted, and the read goes on.
    if (decoder_.decode(buffer.first(n), scratch_.get()) == FeedStatus::kAccepted) {
      std::swap(newest_, scratch_);
      got = true;
    }
  }
  return got ? newest_.get() : nullptr;
}

}  // namespace i2x::tracks
