#include "i2x/io/signal_can_codec.h"

#include <boost/crc.hpp>

namespace i2x::io {
namespace {

// CRC-8/SAE-J1850 as the DBC's crc8 comment specifies.
using Crc8SaeJ1850 = boost::crc_optimal<8, 0x1D, 0xFF, 0xFF, false, false>;

// Built by appending: GCC 12 warns falsely (-Wrestrict) on "literal" + std::string.
std::string signal_name(const char* base, int slot) {
  std::string name = base;
  if (slot >= 0) {
    name += '_';
    name += std::to_string(slot);
  }
  return name;
}

bool bind(const DbcMessage& msg, const std::string& name, DbcSignal* out, std::string* error) {
  const DbcSignal* s = msg.find_signal(name);
  if (s == nullptr) {
    *error = "DBC message " + msg.name + " has no signal " + name;
    return false;
  }
  if (s->length > 32) {
    *error = "DBC signal " + name + " is wider than 32 bits";
    return false;
  }
  *out = *s;
  return true;
}

// The DBC marks an unknown time with the all-ones raw value (0xFFFF).
bool is_unknown_time(const DbcSignal& s, int64_t raw) {
  return !s.is_signed && raw == (int64_t{1} << s.length) - 1;
}

bool read_time(const DbcSignal& s, std::span<const uint8_t> data, float* seconds) {
  const int64_t raw = dbc_raw(s, data);
  if (is_unknown_time(s, raw)) {
    *seconds = -1.0f;
    return true;
  }
  if (!dbc_in_range(s, raw)) return false;
  *seconds = static_cast<float>(dbc_physical(s, raw));
  return true;
}

void put_time(const DbcSignal& s, float seconds, std::span<uint8_t> data) {
  dbc_put_raw(s, seconds < 0.0f ? (int64_t{1} << s.length) - 1 : dbc_raw_of(s, seconds), data);
}

}  // namespace

const char* to_string(CanError error) {
  switch (error) {
    case CanError::kUnknownId:
      return "unknown_id";
    case CanError::kWrongLength:
      return "wrong_length";
    case CanError::kWrongFormat:
      return "wrong_format";
    case CanError::kRemoteFrame:
      return "remote_frame";
    case CanError::kErrorFrame:
      return "error_frame";
    case CanError::kOutOfRange:
      return "out_of_range";
    case CanError::kBadCrc:
      return "bad_crc";
    case CanError::kBadAliveCounter:
      return "bad_alive_counter";
    case CanError::kCount:
      break;
  }
  return "none";
}

std::optional<SignalCanCodec> SignalCanCodec::create(const Dbc& dbc, std::string* error) {
  const DbcMessage* hb = dbc.find_message("CTRL_HEARTBEAT");
  const DbcMessage* st = dbc.find_message("SG_STATE");
  const DbcMessage* fd = dbc.find_message("SG_STATE_FD");
  if (hb == nullptr || st == nullptr || fd == nullptr) {
    *error = "DBC lacks CTRL_HEARTBEAT, SG_STATE or SG_STATE_FD";
    return std::nullopt;
  }
  SignalCanCodec c;
  c.heartbeat_id_ = hb->id;
  c.state_id_ = st->id;
  c.state_fd_id_ = fd->id;
  c.heartbeat_length_ = hb->length;
  c.state_length_ = st->length;
  c.state_fd_length_ = fd->length;
  c.heartbeat_fd_ = hb->fd;
  c.state_fd_format_ = st->fd;
  c.state_fd_fd_ = fd->fd;
  if (hb->extended || st->extended || fd->extended) {
    *error = "the codec expects 11-bit ids";
    return std::nullopt;
  }
  // slot -1: SG_STATE's unsuffixed names; slot i: SG_STATE_FD's "<name>_i".
  auto bind_group = [&](const DbcMessage& msg, int slot, GroupLayout* g) {
    return bind(msg, signal_name("group_id", slot), &g->group_id, error) &&
           bind(msg, signal_name("event_state", slot), &g->event_state, error) &&
           bind(msg, signal_name("movement", slot), &g->movement, error) &&
           bind(msg, signal_name("likely_end", slot), &g->likely_end, error) &&
           bind(msg, signal_name("min_end", slot), &g->min_end, error) &&
           bind(msg, signal_name("max_end", slot), &g->max_end, error);
  };
  HeartbeatLayout& h = c.heartbeat_;
  if (!bind(*hb, "alive_counter", &h.alive_counter, error) ||
      !bind(*hb, "controller_mode", &h.controller_mode, error) ||
      !bind(*hb, "num_groups", &h.num_groups, error) ||
      !bind(*hb, "cycle_time", &h.cycle_time, error) || !bind(*hb, "crc8", &h.crc8, error) ||
      !bind_group(*st, -1, &c.state_)) {
    return std::nullopt;
  }
  if (h.crc8.length != 8 || h.crc8.start_bit % 8 != 0 || !h.crc8.little_endian ||
      h.alive_counter.length > 8) {
    *error = "crc8 must be one whole byte and alive_counter at most 8 bits";
    return std::nullopt;
  }
  while (c.fd_slot_count_ < CanDecodeResult::kMaxGroups &&
         fd->find_signal(signal_name("group_id", c.fd_slot_count_)) != nullptr) {
    if (!bind_group(*fd, c.fd_slot_count_, &c.fd_slots_[static_cast<size_t>(c.fd_slot_count_)]))
      return std::nullopt;
    ++c.fd_slot_count_;
  }
  if (fd->find_signal(signal_name("group_id", c.fd_slot_count_)) != nullptr) {
    *error = "SG_STATE_FD has more than 8 group slots";
    return std::nullopt;
  }
  return c;
}

bool SignalCanCodec::decode_group(const GroupLayout& g, std::span<const uint8_t> data,
                                  int64_t time_ns, SignalGroupState* out, CanError* error) const {
  const int64_t group = dbc_raw(g.group_id, data);
  const int64_t event = dbc_raw(g.event_state, data);
  const int64_t movement = dbc_raw(g.movement, data);
  SignalGroupState s;
  // The enum bounds guard the casts even if the DBC's ranges were widened.
  if (!dbc_in_range(g.group_id, group) || group > kMaxSignalGroups ||
      !dbc_in_range(g.event_state, event) ||
      event > static_cast<int64_t>(EventState::kCautionConflictingTraffic) ||
      !dbc_in_range(g.movement, movement) || movement > static_cast<int64_t>(Movement::kBicycle) ||
      !read_time(g.likely_end, data, &s.likely_end_s) ||
      !read_time(g.min_end, data, &s.min_end_s) || !read_time(g.max_end, data, &s.max_end_s)) {
    *error = CanError::kOutOfRange;
    return false;
  }
  s.group_id = static_cast<uint8_t>(group);
  s.event_state = static_cast<EventState>(event);
  s.color = color_of(s.event_state);
  s.movement = static_cast<Movement>(movement);
  s.updated_ns = time_ns;
  *out = s;
  return true;
}

void SignalCanCodec::encode_group(const GroupLayout& g, const SignalGroupState& s,
                                  std::span<uint8_t> data) const {
  dbc_put_raw(g.group_id, s.group_id, data);
  dbc_put_raw(g.event_state, static_cast<int64_t>(s.event_state), data);
  dbc_put_raw(g.movement, static_cast<int64_t>(s.movement), data);
  put_time(g.likely_end, s.likely_end_s, data);
  put_time(g.min_end, s.min_end_s, data);
  put_time(g.max_end, s.max_end_s, data);
}

bool SignalCanCodec::decode_heartbeat(const CanFrame& f, ControllerHeartbeat* out,
                                      CanError* error) {
  const HeartbeatLayout& h = heartbeat_;
  const std::span<const uint8_t> data = f.payload();
  Crc8SaeJ1850 crc;
  crc.process_bytes(data.data(), static_cast<size_t>(h.crc8.start_bit / 8));
  if (crc.checksum() != dbc_raw(h.crc8, data)) {
    *error = CanError::kBadCrc;
    return false;
  }
  const int64_t counter = dbc_raw(h.alive_counter, data);
  const int64_t wrap_mask = (int64_t{1} << h.alive_counter.length) - 1;
  const bool counter_ok =
      !have_alive_counter_ || counter == ((last_alive_counter_ + 1) & wrap_mask);
  // Resynchronise on every CRC-valid counter so one lost frame costs one frame.
  const bool frozen = have_alive_counter_ && counter == last_alive_counter_;
  if (!frozen) last_alive_counter_ = counter;
  have_alive_counter_ = true;
  if (!counter_ok) {
    *error = CanError::kBadAliveCounter;
    return false;
  }
  const int64_t mode = dbc_raw(h.controller_mode, data);
  const int64_t groups = dbc_raw(h.num_groups, data);
  float cycle_s = -1.0f;
  if (!dbc_in_range(h.controller_mode, mode) || !dbc_in_range(h.num_groups, groups) ||
      groups > kMaxSignalGroups || !read_time(h.cycle_time, data, &cycle_s)) {
    *error = CanError::kOutOfRange;
    return false;
  }
  out->alive_counter = static_cast<uint8_t>(counter);
  out->controller_mode = static_cast<uint8_t>(mode);
  out->num_groups = static_cast<uint8_t>(groups);
  out->cycle_time_s = cycle_s;
  return true;
}

void SignalCanCodec::reject(CanDecodeResult* out, CanError error) {
  ++errors_[static_cast<size_t>(error)];
  if (out->rejected++ == 0) out->first_error = error;
}

void SignalCanCodec::decode(const CanFrame& f, int64_t time_ns, CanDecodeResult* out) {
  out->group_count = 0;
  out->has_heartbeat = false;
  out->rejected = 0;
  out->first_error = CanError::kCount;
  if (f.error) return reject(out, CanError::kErrorFrame);
  if (f.extended || (f.id != heartbeat_id_ && f.id != state_id_ && f.id != state_fd_id_))
    return reject(out, CanError::kUnknownId);
  if (f.remote) return reject(out, CanError::kRemoteFrame);
  CanError error = CanError::kCount;
  if (f.id == heartbeat_id_) {
    if (f.fd != heartbeat_fd_) return reject(out, CanError::kWrongFormat);
    if (f.length != heartbeat_length_) return reject(out, CanError::kWrongLength);
    if (!decode_heartbeat(f, &out->heartbeat, &error)) return reject(out, error);
    out->has_heartbeat = true;
  } else if (f.id == state_id_) {
    if (f.fd != state_fd_format_) return reject(out, CanError::kWrongFormat);
    if (f.length != state_length_) return reject(out, CanError::kWrongLength);
    if (!decode_group(state_, f.payload(), time_ns, &out->groups[0], &error))
      return reject(out, error);
    out->group_count = 1;
  } else {
    if (f.fd != state_fd_fd_) return reject(out, CanError::kWrongFormat);
    if (f.length != state_fd_length_) return reject(out, CanError::kWrongLength);
    for (int i = 0; i < fd_slot_count_; ++i) {
      const GroupLayout& slot = fd_slots_[static_cast<size_t>(i)];
      if (dbc_raw(slot.group_id, f.payload()) == 0) continue;  // empty slot
      if (decode_group(slot, f.payload(), time_ns, &out->groups[out->group_count], &error))
        ++out->group_count;
      else
        reject(out, error);
    }
    if (out->group_count == 0 && out->rejected > 0) return;
  }
  ++accepted_frames_;
}

bool SignalCanCodec::decode_record(std::span<const uint8_t> record, int64_t time_ns,
                                   SignalGroupState* out, CanError* error) const {
  if (record.size() != static_cast<size_t>(state_length_)) {
    *error = CanError::kWrongLength;
    return false;
  }
  return decode_group(state_, record, time_ns, out, error);
}

void SignalCanCodec::encode_record(const SignalGroupState& state, std::span<uint8_t> record) const {
  encode_group(state_, state, record);
}

CanFrame SignalCanCodec::encode_state(const SignalGroupState& state) const {
  CanFrame f;
  f.id = state_id_;
  f.fd = state_fd_format_;
  f.length = static_cast<uint8_t>(state_length_);
  encode_group(state_, state, f.data);
  return f;
}

CanFrame SignalCanCodec::encode_state_fd(std::span<const SignalGroupState> states) const {
  CanFrame f;
  f.id = state_fd_id_;
  f.fd = state_fd_fd_;
  f.length = static_cast<uint8_t>(state_fd_length_);
  for (size_t i = 0; i < states.size() && i < static_cast<size_t>(fd_slot_count_); ++i)
    encode_group(fd_slots_[i], states[i], f.data);
  return f;
}

CanFrame SignalCanCodec::encode_heartbeat(const ControllerHeartbeat& hb) const {
  CanFrame f;
  f.id = heartbeat_id_;
  f.fd = heartbeat_fd_;
  f.length = static_cast<uint8_t>(heartbeat_length_);
  const HeartbeatLayout& h = heartbeat_;
  dbc_put_raw(h.alive_counter, hb.alive_counter, f.data);
  dbc_put_raw(h.controller_mode, hb.controller_mode, f.data);
  dbc_put_raw(h.num_groups, hb.num_groups, f.data);
  put_time(h.cycle_time, hb.cycle_time_s, f.data);
  Crc8SaeJ1850 crc;
  crc.process_bytes(f.data.data(), static_cast<size_t>(h.crc8.start_bit / 8));
  dbc_put_raw(h.crc8, crc.checksum(), f.data);
  return f;
}

}  // namespace i2x::io
