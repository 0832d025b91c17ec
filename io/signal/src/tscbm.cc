#include "i2x/io/tscbm.h"

namespace i2x::io {
namespace {

// Type, count, 16 blocks of 13, 11 masks, 7 single bytes, milliseconds: the
// field reads in parse_tscbm add up to the short form exactly.
static_assert(2 + kTscbmPhases * 13 + 11 * 2 + 7 + 2 == kTscbmShortSize);
static_assert(kTscbmShortSize + 4 == kTscbmLongSize);

// Reads the blob front to back, so offsets follow from the field order alone.
class BigEndianReader {
 public:
  explicit BigEndianReader(std::span<const uint8_t> bytes) : bytes_(bytes) {}
  uint8_t u8() { return bytes_[position_++]; }
  uint16_t u16() {
    const auto hi = static_cast<uint16_t>(bytes_[position_] << 8);
    position_ += 2;
    return static_cast<uint16_t>(hi | bytes_[position_ - 1]);
  }

 private:
  std::span<const uint8_t> bytes_;
  size_t position_ = 0;
};

float seconds_of(uint16_t tenths) {
  return tenths == kTscbmUnknownTime ? -1.0f : static_cast<float>(tenths) * 0.1f;
}

bool bit(uint16_t mask, int number) { return (mask >> (number - 1)) & 1u; }

}  // namespace

const char* to_string(TscbmError error) {
  switch (error) {
    case TscbmError::kWrongLength:
      return "wrong_length";
    case TscbmError::kWrongType:
      return "wrong_type";
    case TscbmError::kWrongBlockCount:
      return "wrong_block_count";
    case TscbmError::kBadPhaseNumber:
      return "bad_phase_number";
    case TscbmError::kConflictingColor:
      return "conflicting_color";
    case TscbmError::kMinAboveMax:
      return "min_above_max";
    case TscbmError::kBadTimeOfDay:
      return "bad_time_of_day";
    case TscbmError::kCount:
      break;
  }
  return "none";
}

bool parse_tscbm(std::span<const uint8_t> bytes, TscbmMessage* out, TscbmError* error) {
  if (bytes.size() != kTscbmShortSize && bytes.size() != kTscbmLongSize) {
    *error = TscbmError::kWrongLength;
    return false;
  }
  BigEndianReader r(bytes);
  if (r.u8() != kTscbmType) {
    *error = TscbmError::kWrongType;
    return false;
  }
  TscbmMessage m;
  m.block_count = r.u8();
  if (m.block_count != kTscbmPhases) {
    *error = TscbmError::kWrongBlockCount;
    return false;
  }
  for (int i = 0; i < kTscbmPhases; ++i) {
    TscbmPhaseTimes& b = m.blocks[static_cast<size_t>(i)];
    b.phase = r.u8();
    b.vehicle_min = r.u16();
    b.vehicle_max = r.u16();
    b.pedestrian_min = r.u16();
    b.pedestrian_max = r.u16();
    b.overlap_min = r.u16();
    b.overlap_max = r.u16();
    if (b.phase != i + 1) {
      *error = TscbmError::kBadPhaseNumber;
      return false;
    }
  }
  m.phase_reds = r.u16();
  m.phase_yellows = r.u16();
  m.phase_greens = r.u16();
  m.dont_walks = r.u16();
  m.pedestrian_clears = r.u16();
  m.walks = r.u16();
  m.overlap_reds = r.u16();
  m.overlap_yellows = r.u16();
  m.overlap_greens = r.u16();
  m.flashing_phases = r.u16();
  m.flashing_overlaps = r.u16();
  m.intersection_status = r.u8();
  m.timebase_action = r.u8();
  m.discontinuous_change = r.u8();
  m.sequence = r.u8();
  m.hour = r.u8();
  m.minute = r.u8();
  m.second = r.u8();
  m.millisecond = r.u16();
  // V2X-Hub's own NTCIP 1202 test message carries second = 197.
  m.time_of_day_valid = m.hour <= 23 && m.minute <= 59 && m.second <= 60 && m.millisecond <= 999;
  m.has_pedestrian_fields = bytes.size() == kTscbmLongSize;
  if (m.has_pedestrian_fields) {
    m.pedestrian_calls = r.u16();
    m.pedestrian_detects = r.u16();
  }
  *out = m;
  return true;
}

std::vector<TscbmMapping> one_to_one_tscbm_mapping(int phases) {
  std::vector<TscbmMapping> mapping;
  for (int p = 1; p <= phases && p <= kTscbmPhases; ++p)
    mapping.push_back({static_cast<uint8_t>(p), static_cast<uint8_t>(p), TscbmOutput::kVehiclePhase,
                       Movement::kUnknown, false});
  return mapping;
}

std::optional<TscbmDecoder> TscbmDecoder::create(std::span<const TscbmMapping> mapping,
                                                 std::string* error) {
  if (mapping.size() > static_cast<size_t>(kMaxSignalGroups)) {
    *error = "more than 32 TSCBM mappings";
    return std::nullopt;
  }
  TscbmDecoder d;
  std::array<bool, kMaxSignalGroups + 1> used{};
  for (const TscbmMapping& m : mapping) {
    if (m.number < 1 || m.number > kTscbmPhases || m.group_id < 1 ||
        m.group_id > kMaxSignalGroups) {
      *error = "TSCBM mapping of phase " + std::to_string(m.number) + " to group " +
               std::to_string(m.group_id) + ": numbers must be 1..16, groups 1..32";
      return std::nullopt;
    }
    if (used[m.group_id]) {
      *error = "TSCBM mapping drives group " + std::to_string(m.group_id) + " twice";
      return std::nullopt;
    }
    used[m.group_id] = true;
    d.mapping_[static_cast<size_t>(d.mapping_count_++)] = m;
  }
  return d;
}

bool TscbmDecoder::group_of(const TscbmMapping& m, const TscbmMessage& msg, int64_t time_ns,
                            SignalGroupState* out, TscbmError* error) const {
  const TscbmPhaseTimes& b = msg.blocks[m.number - 1u];
  bool red = false, yellow = false, green = false, flashing = false;
  uint16_t min_time = 0, max_time = 0;
  switch (m.output) {
    case TscbmOutput::kVehiclePhase:
      red = bit(msg.phase_reds, m.number);
      yellow = bit(msg.phase_yellows, m.number);
      green = bit(msg.phase_greens, m.number);
      flashing = bit(msg.flashing_phases, m.number);
      min_time = b.vehicle_min;
      max_time = b.vehicle_max;
      break;
    case TscbmOutput::kPedestrianPhase:
      red = bit(msg.dont_walks, m.number);
      yellow = bit(msg.pedestrian_clears, m.number);
      green = bit(msg.walks, m.number);
      min_time = b.pedestrian_min;
      max_time = b.pedestrian_max;
      break;
    case TscbmOutput::kOverlap:
      red = bit(msg.overlap_reds, m.number);
      yellow = bit(msg.overlap_yellows, m.number);
      green = bit(msg.overlap_greens, m.number);
      flashing = bit(msg.flashing_overlaps, m.number);
      min_time = b.overlap_min;
      max_time = b.overlap_max;
      break;
  }
  if (int{red} + int{yellow} + int{green} > 1) {
    *error = TscbmError::kConflictingColor;
    return false;
  }
  if (min_time != kTscbmUnknownTime && max_time != kTscbmUnknownTime && min_time > max_time) {
    *error = TscbmError::kMinAboveMax;
    return false;
  }
  SignalGroupState s;
  s.group_id = m.group_id;
  s.movement = m.movement;
  if (red)
    s.event_state = flashing ? EventState::kStopThenProceed : EventState::kStopAndRemain;
  else if (yellow)
    s.event_state = flashing       ? EventState::kCautionConflictingTraffic
                    : m.permissive ? EventState::kPermissiveClearance
                                   : EventState::kProtectedClearance;
  else if (green)
    s.event_state = m.permissive ? EventState::kPermissiveMovementAllowed
                                 : EventState::kProtectedMovementAllowed;
  else
    s.event_state = EventState::kDark;  // no output lit: not a colour to guess
  s.color = color_of(s.event_state);
  s.min_end_s = seconds_of(min_time);
  s.max_end_s = seconds_of(max_time);
  // TSCBM carries no likely time; only a fixed end (min == max) is certain.
  s.likely_end_s = (min_time == max_time) ? s.min_end_s : -1.0f;
  s.updated_ns = time_ns;
  *out = s;
  return true;
}

int TscbmDecoder::decode(std::span<const uint8_t> bytes, int64_t time_ns,
                         std::span<SignalGroupState> out) {
  TscbmError error{};
  TscbmMessage message;
  if (!parse_tscbm(bytes, &message, &error)) {
    ++errors_[static_cast<size_t>(error)];
    return 0;
  }
  return decode(message, time_ns, out);
}

int TscbmDecoder::decode(const TscbmMessage& message, int64_t time_ns,
                         std::span<SignalGroupState> out) {
  message_ = message;
  ++accepted_;
  if (!message.time_of_day_valid) ++errors_[static_cast<size_t>(TscbmError::kBadTimeOfDay)];
  int n = 0;
  for (int i = 0; i < mapping_count_ && static_cast<size_t>(n) < out.size(); ++i) {
    TscbmError error{};
    if (group_of(mapping_[static_cast<size_t>(i)], message, time_ns, &out[static_cast<size_t>(n)],
                 &error))
      ++n;
    else
      ++errors_[static_cast<size_t>(error)];
  }
  return n;
}

}  // namespace i2x::io
