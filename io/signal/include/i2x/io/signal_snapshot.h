// The one picture of the signal controller that every source (CAN, serial,
// NTCIP 1202 TSCBM) produces and the runtime consumes.
#pragma once

#include <array>
#include <cstdint>

namespace i2x::io {

inline constexpr int kMaxSignalGroups = 32;

// J2735 MovementPhaseState, as carried by the DBC's event_state signal.
enum class EventState : uint8_t {
  kUnavailable = 0,
  kDark = 1,
  kStopThenProceed = 2,  // flashing red
  kStopAndRemain = 3,    // red
  kPreMovement = 4,      // red + amber
  kPermissiveMovementAllowed = 5,
  kProtectedMovementAllowed = 6,
  kPermissiveClearance = 7,        // yellow
  kProtectedClearance = 8,         // yellow
  kCautionConflictingTraffic = 9,  // flashing yellow
};

// The V2X-Seq colours the model sees. kUnknown is never guessed into a colour.
enum class SignalColor : uint8_t { kUnknown = 0, kRed = 1, kYellow = 2, kGreen = 3 };

enum class Movement : uint8_t {
  kUnknown = 0,
  kStraight = 1,
  kLeft = 2,
  kRight = 3,
  kUTurn = 4,
  kPedestrian = 5,
  kBicycle = 6,
};

constexpr SignalColor color_of(EventState s) {
  switch (s) {
    case EventState::kStopThenProceed:
    case EventState::kStopAndRemain:
    case EventState::kPreMovement:
      return SignalColor::kRed;
    case EventState::kPermissiveMovementAllowed:
    case EventState::kProtectedMovementAllowed:
      return SignalColor::kGreen;
    case EventState::kPermissiveClearance:
    case EventState::kProtectedClearance:
    case EventState::kCautionConflictingTraffic:
      return SignalColor::kYellow;
    default:
      return SignalColor::kUnknown;
  }
}

// Times are seconds from the snapshot's time; a negative value means unknown.
struct SignalGroupState {
  uint8_t group_id = 0;  // 1..kMaxSignalGroups; 0 = slot unused
  EventState event_state = EventState::kUnavailable;
  SignalColor color = SignalColor::kUnknown;
  Movement movement = Movement::kUnknown;
  float likely_end_s = -1.0f;
  float min_end_s = -1.0f;
  float max_end_s = -1.0f;
  int64_t updated_ns = 0;  // monotonic time of the last accepted update of this group
};

struct SignalSnapshot {
  int64_t time_ns = 0;  // monotonic time the snapshot describes
  // Indexed by group_id - 1.
  std::array<SignalGroupState, kMaxSignalGroups> groups{};
  bool controller_stale = true;  // no valid update within the silence timeout
  int64_t age_ns = -1;           // time since the newest accepted update; -1 = never
};

}  // namespace i2x::io
