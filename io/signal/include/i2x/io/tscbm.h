// NTCIP 1202 v03 "TSCBM" SPaT broadcast blob (big-endian, 241 or 245 bytes), as
// real signal controllers stream it over UDP at 10 Hz, and its decoding into
// SignalGroupState through a configurable phase-to-signal-group mapping.
// Layout: ../shared/data/real/README.md ("TSCBM layout").
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "i2x/io/signal_snapshot.h"

namespace i2x::io {

inline constexpr uint8_t kTscbmType = 0xCD;
inline constexpr int kTscbmPhases = 16;
inline constexpr int kTscbmShortSize = 241;  // without pedestrian call/detect
inline constexpr int kTscbmLongSize = 245;
inline constexpr uint16_t kTscbmUnknownTime = 0xFFFF;

struct TscbmPhaseTimes {  // tenths of a second from now; kTscbmUnknownTime = unknown
  uint8_t phase = 0;
  uint16_t vehicle_min = 0, vehicle_max = 0;
  uint16_t pedestrian_min = 0, pedestrian_max = 0;
  uint16_t overlap_min = 0, overlap_max = 0;
};

// The blob field by field; bit i of a mask stands for phase (or overlap) i + 1.
struct TscbmMessage {
  uint8_t block_count = 0;
  std::array<TscbmPhaseTimes, kTscbmPhases> blocks{};
  uint16_t phase_reds = 0, phase_yellows = 0, phase_greens = 0;
  uint16_t dont_walks = 0, pedestrian_clears = 0, walks = 0;
  uint16_t overlap_reds = 0, overlap_yellows = 0, overlap_greens = 0;
  uint16_t flashing_phases = 0, flashing_overlaps = 0;
  uint8_t intersection_status = 0;
  uint8_t timebase_action = 0;
  uint8_t discontinuous_change = 0;
  uint8_t sequence = 0;
  uint8_t hour = 0, minute = 0, second = 0;
  uint16_t millisecond = 0;
  // False when the time of day cannot be (hour > 23, minute > 59, second > 60,
  // millisecond > 999). Nothing is decoded from it (group times are relative
  // to arrival), so the message is still used; the decoder counts it.
  bool time_of_day_valid = true;
  bool has_pedestrian_fields = false;  // 245-byte form
  uint16_t pedestrian_calls = 0, pedestrian_detects = 0;
};

enum class TscbmError : uint8_t {
  kWrongLength,       // neither 241 nor 245 bytes
  kWrongType,         // byte 0 is not 0xCD
  kWrongBlockCount,   // byte 1 is not 16
  kBadPhaseNumber,    // a block's phase number is not its position (1..16)
  kConflictingColor,  // a mapped phase lit in two colours at once (per phase)
  kMinAboveMax,       // min time to change above max (per phase)
  kBadTimeOfDay,      // a time of day that cannot be (per message; the message is still used)
  kCount,
};
const char* to_string(TscbmError error);

// The whole-message checks; no mapping involved.
bool parse_tscbm(std::span<const uint8_t> bytes, TscbmMessage* out, TscbmError* error);

enum class TscbmOutput : uint8_t { kVehiclePhase, kPedestrianPhase, kOverlap };

struct TscbmMapping {
  uint8_t number = 0;    // phase or overlap number, 1..16
  uint8_t group_id = 0;  // signal group it drives, 1..kMaxSignalGroups
  TscbmOutput output = TscbmOutput::kVehiclePhase;
  Movement movement = Movement::kUnknown;
  bool permissive = false;  // green/yellow as permissive rather than protected
};

// Phases 1..n as vehicle groups 1..n, the common default of an 8-phase NEMA dual ring.
std::vector<TscbmMapping> one_to_one_tscbm_mapping(int phases = 8);

// A site's mapping as JSON, read at start-up:
//   [{"phase": 2, "group": 2, "output": "vehicle", "movement": "straight",
//     "permissive": false}, ...]
// "output" is vehicle | pedestrian | overlap (default vehicle); "movement" one of
// the Movement names (default unknown); "permissive" defaults to false.
// Returns false with *error naming the entry and field.
bool parse_tscbm_mapping(std::string_view json_text, std::vector<TscbmMapping>* mapping,
                         std::string* error);
bool load_tscbm_mapping(const std::string& path, std::vector<TscbmMapping>* mapping,
                        std::string* error);

class TscbmDecoder {
 public:
  // Checks the mapping at start-up: numbers 1..16, group ids 1..32, unique groups.
  static std::optional<TscbmDecoder> create(std::span<const TscbmMapping> mapping,
                                            std::string* error);

  // Fills out[0..n) with the mapped groups (updated_ns = time_ns), returns n.
  // A message-level error yields 0; a bad phase costs only its own group.
  int decode(std::span<const uint8_t> bytes, int64_t time_ns, std::span<SignalGroupState> out);
  // As decode, from an already parsed message.
  int decode(const TscbmMessage& message, int64_t time_ns, std::span<SignalGroupState> out);

  uint64_t count(TscbmError error) const { return errors_[static_cast<size_t>(error)]; }
  uint64_t accepted_messages() const { return accepted_; }
  const TscbmMessage& last_message() const { return message_; }

 private:
  TscbmDecoder() = default;
  bool group_of(const TscbmMapping& m, const TscbmMessage& msg, int64_t time_ns,
                SignalGroupState* out, TscbmError* error) const;

  std::array<TscbmMapping, kMaxSignalGroups> mapping_{};
  int mapping_count_ = 0;
  TscbmMessage message_;
  uint64_t accepted_ = 0;
  std::array<uint64_t, static_cast<size_t>(TscbmError::kCount)> errors_{};
};

}  // namespace i2x::io
