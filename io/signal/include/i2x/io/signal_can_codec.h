// Decodes (and, for tools and tests, encodes) the signal controller's CAN
// frames exactly as io/signal_controller.dbc describes them. The codec binds to
// the DBC's messages and signals by name once at start-up; decoding afterwards
// reads only the frame and preallocated state: no heap, no exceptions.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>

#include "i2x/io/can_frame.h"
#include "i2x/io/dbc.h"
#include "i2x/io/signal_snapshot.h"

namespace i2x::io {

// Why a frame (or one group slot of an FD frame) was rejected.
enum class CanError : uint8_t {
  kUnknownId,
  kWrongLength,  // DLC differs from the DBC's message length
  kWrongFormat,  // classic frame for an FD message or the other way round
  kRemoteFrame,
  kErrorFrame,       // bus error reported by the CAN controller
  kOutOfRange,       // a value outside the DBC's [min|max]
  kBadCrc,           // heartbeat CRC-8 mismatch
  kBadAliveCounter,  // heartbeat counter repeated (frozen sender) or skipped
  kCount,
};
const char* to_string(CanError error);

struct ControllerHeartbeat {
  uint8_t alive_counter = 0;
  uint8_t controller_mode = 0;  // VAL_ controller_mode: 0 off .. 4 preempt
  uint8_t num_groups = 0;
  float cycle_time_s = -1.0f;  // negative: unknown
};

struct CanDecodeResult {
  static constexpr int kMaxGroups = 8;  // slots of SG_STATE_FD
  std::array<SignalGroupState, kMaxGroups> groups{};
  int group_count = 0;
  bool has_heartbeat = false;
  ControllerHeartbeat heartbeat;
  int rejected = 0;  // rejected frames or slots in this call
  CanError first_error = CanError::kCount;
};

class SignalCanCodec {
 public:
  // Fails (with *error set) when the DBC lacks a message or signal the codec
  // needs, or a signal has a shape the codec cannot hold.
  static std::optional<SignalCanCodec> create(const Dbc& dbc, std::string* error);

  // Decodes one frame. Accepted groups carry updated_ns = time_ns. Each
  // rejection is counted by cause; in an FD frame a bad slot does not cost the
  // good ones.
  void decode(const CanFrame& frame, int64_t time_ns, CanDecodeResult* out);

  // One group record in the SG_STATE layout (the serial protocol's payload unit).
  int record_size() const { return state_length_; }
  bool decode_record(std::span<const uint8_t> record, int64_t time_ns, SignalGroupState* out,
                     CanError* error) const;
  void encode_record(const SignalGroupState& state, std::span<uint8_t> record) const;

  // Frames as a controller sends them (simulators, tests, fuzz seeds).
  CanFrame encode_state(const SignalGroupState& state) const;
  CanFrame encode_state_fd(std::span<const SignalGroupState> states) const;  // up to 8
  CanFrame encode_heartbeat(const ControllerHeartbeat& heartbeat) const;

  // The ids to let through a SocketCAN filter.
  std::array<uint32_t, 3> ids() const { return {heartbeat_id_, state_id_, state_fd_id_}; }

  uint64_t count(CanError error) const { return errors_[static_cast<size_t>(error)]; }
  uint64_t accepted_frames() const { return accepted_frames_; }

 private:
  struct GroupLayout {
    DbcSignal group_id, event_state, movement, likely_end, min_end, max_end;
  };
  struct HeartbeatLayout {
    DbcSignal alive_counter, controller_mode, num_groups, cycle_time, crc8;
  };

  SignalCanCodec() = default;
  bool decode_group(const GroupLayout& layout, std::span<const uint8_t> data, int64_t time_ns,
                    SignalGroupState* out, CanError* error) const;
  void encode_group(const GroupLayout& layout, const SignalGroupState& state,
                    std::span<uint8_t> data) const;
  bool decode_heartbeat(const CanFrame& frame, ControllerHeartbeat* out, CanError* error);
  void reject(CanDecodeResult* out, CanError error);

  uint32_t heartbeat_id_ = 0, state_id_ = 0, state_fd_id_ = 0;
  int heartbeat_length_ = 0, state_length_ = 0, state_fd_length_ = 0;
  bool heartbeat_fd_ = false, state_fd_format_ = false, state_fd_fd_ = true;
  HeartbeatLayout heartbeat_;
  GroupLayout state_;
  std::array<GroupLayout, CanDecodeResult::kMaxGroups> fd_slots_{};
  int fd_slot_count_ = 0;

  bool have_alive_counter_ = false;
  int64_t last_alive_counter_ = 0;
  std::array<uint64_t, static_cast<size_t>(CanError::kCount)> errors_{};
  uint64_t accepted_frames_ = 0;
};

}  // namespace i2x::io
