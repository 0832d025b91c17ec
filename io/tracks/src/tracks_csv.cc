#include "i2x/tracks/tracks_csv.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <string_view>
#include <vector>

namespace i2x::tracks {
namespace {

constexpr std::string_view kHeader =
    "city,timestamp,id,type,sub_type,tag,x,y,z,length,width,height,theta,v_x,v_y,intersect_id";
constexpr size_t kColumns = 16;

std::string upper(std::string_view s) {
  std::string u(s);
  for (char& c : u) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return u;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.back() == '\r' || s.back() == ' ')) s.remove_suffix(1);
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  return s;
}

// strtod accepts "nan" and "inf", which must be seen to be counted.
bool parse_double(std::string_view s, double* out) {
  s = trim(s);
  if (s.empty()) return false;
  const std::string text(s);
  char* end = nullptr;
  *out = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size();
}

bool parse_id(std::string_view s, uint32_t* out) {
  s = trim(s);
  double value = 0;
  // V2X-Seq ids are integers, sometimes written as floats ("123.0").
  if (!parse_double(s, &value) || !(value >= 0.0) || value > 4294967295.0 ||
      value != std::floor(value)) {
    return false;
  }
  *out = static_cast<uint32_t>(value);
  return true;
}

}  // namespace

AgentType agent_type_from_names(const std::string& type, const std::string& sub_type) {
  static const std::map<std::string, AgentType, std::less<>> kNames{
      {"CAR", AgentType::kCar},
      {"VAN", AgentType::kCar},
      {"VEHICLE", AgentType::kCar},
      {"BUS", AgentType::kBus},
      {"TRUCK", AgentType::kTruck},
      {"MOTORCYCLIST", AgentType::kMotorcycle},
      {"MOTORCYCLE", AgentType::kMotorcycle},
      {"BICYCLE", AgentType::kBicycle},
      {"CYCLIST", AgentType::kBicycle},
      {"TRICYCLIST", AgentType::kBicycle},
      {"PEDESTRIAN", AgentType::kPedestrian},
  };
  // The sub_type is the finer one (VEHICLE + BUS is a bus).
  for (const std::string& name : {upper(sub_type), upper(type)}) {
    if (const auto it = kNames.find(std::string(trim(name))); it != kNames.end()) return it->second;
  }
  return AgentType::kUnknown;
}

bool TracksCsvReplay::load(const std::string& path, std::string* error) {
  tracks_.clear();
  frames_.clear();
  next_ = 0;
  counters_ = CsvCounters{};
  if (!current_) current_ = std::make_unique<TrackFrame>();
  std::ifstream in(path);
  if (!in) {
    if (error) *error = path + ": cannot open";
    return false;
  }
  std::string line;
  if (!std::getline(in, line) || trim(line) != kHeader) {
    if (error)
      *error = path + ": not a V2X-Seq tracks CSV (header must be " + std::string(kHeader) + ")";
    return false;
  }
  // Every well-formed row in file order, keyed by its time in microseconds, so
  // that rows of one frame meet even when the file is not sorted.
  struct Row {
    int64_t time_us;
    double timestamp_s;
    Track track;
  };
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    if (trim(line).empty()) continue;
    ++counters_.rows;
    std::array<std::string_view, kColumns> f{};
    size_t n = 0;
    std::string_view rest(line);
    for (;;) {
      const size_t comma = rest.find(',');
      if (n < kColumns) f[n] = rest.substr(0, comma);
      ++n;
      if (comma == std::string_view::npos) break;
      rest.remove_prefix(comma + 1);
    }
    std::array<double, 10> v{};  // timestamp, x, y, z, length, width, height, theta, v_x, v_y
    constexpr std::array<size_t, 10> kNumeric{1, 6, 7, 8, 9, 10, 11, 12, 13, 14};
    bool ok = n == kColumns;
    for (size_t i = 0; ok && i < kNumeric.size(); ++i) ok = parse_double(f[kNumeric[i]], &v[i]);
    uint32_t id = 0;
    if (!ok || !parse_id(f[2], &id)) {
      ++counters_.bad_rows;
      continue;
    }
    if (!std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); })) {
      ++counters_.non_finite;
      continue;
    }
    if (!timestamp_in_range(v[0])) {  // would overflow the cycle's nanosecond times
      ++counters_.bad_timestamp;
      continue;
    }
    Track t;
    t.id = id;
    t.type = agent_type_from_names(std::string(f[3]), std::string(f[4]));
    if (t.type == AgentType::kUnknown) ++counters_.unknown_type;
    t.x = static_cast<float>(v[1]);
    t.y = static_cast<float>(v[2]);
    t.z = static_cast<float>(v[3]);
    t.length = static_cast<float>(v[4]);
    t.width = static_cast<float>(v[5]);
    t.height = static_cast<float>(v[6]);
    t.theta = static_cast<float>(v[7]);
    t.v_x = static_cast<float>(v[8]);
    t.v_y = static_cast<float>(v[9]);
    if (!track_is_finite(t)) {  // finite as double, overflowing as float
      ++counters_.non_finite;
      continue;
    }
    rows.push_back({std::llround(v[0] * 1e6), v[0], t});
  }
  // Stable: within a frame the rows keep their file order, so the first row of
  // an id wins and a frame's time is its first row's, whatever the file order.
  std::stable_sort(rows.begin(), rows.end(),
                   [](const Row& a, const Row& b) { return a.time_us < b.time_us; });
  tracks_.reserve(rows.size());
  for (size_t r = 0; r < rows.size(); ++r) {
    if (r == 0 || rows[r].time_us != rows[r - 1].time_us) {
      frames_.push_back({rows[r].timestamp_s, static_cast<uint32_t>(tracks_.size()), 0});
    }
    FrameIndex& frame = frames_.back();
    const auto begin = tracks_.begin() + frame.first;
    const uint32_t id = rows[r].track.id;
    if (std::any_of(begin, tracks_.end(), [id](const Track& o) { return o.id == id; })) {
      ++counters_.duplicate_id;
      continue;
    }
    if (frame.count == static_cast<uint32_t>(kMaxTracksPerFrame)) {
      ++counters_.too_many;
      continue;
    }
    tracks_.push_back(rows[r].track);
    ++frame.count;
  }
  tracks_.shrink_to_fit();
  return true;
}

CsvFrameView TracksCsvReplay::frame(size_t i) const {
  const FrameIndex& f = frames_[i];
  return {f.timestamp_s, static_cast<uint32_t>(i),
          std::span<const Track>(tracks_).subspan(f.first, f.count)};
}

void TracksCsvReplay::copy_frame(size_t i, TrackFrame* out) const {
  const CsvFrameView f = frame(i);
  const int before = std::clamp(out->num_tracks, 0, kMaxTracksPerFrame);
  out->timestamp_s = f.timestamp_s;
  out->sequence = f.sequence;
  out->num_tracks = static_cast<int>(f.tracks.size());
  std::copy(f.tracks.begin(), f.tracks.end(), out->tracks.begin());
  if (before > out->num_tracks) {
    std::fill(out->tracks.begin() + out->num_tracks, out->tracks.begin() + before, Track{});
  }
}

const TrackFrame* TracksCsvReplay::next() {
  if (next_ >= frames_.size()) return nullptr;
  copy_frame(next_++, current_.get());
  return current_.get();
}

}  // namespace i2x::tracks
