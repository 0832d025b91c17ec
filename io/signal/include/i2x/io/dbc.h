// The subset of the DBC format the signal controller uses, parsed once at
// start-up into a descriptor table. Decoding with a descriptor touches only the
// frame bytes: no allocation, no exceptions.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace i2x::io {

struct DbcSignal {
  std::string name;
  int start_bit = 0;          // DBC numbering: LSB for Intel, MSB for Motorola
  int length = 0;             // 1..64
  bool little_endian = true;  // @1 (Intel); @0 is Motorola
  bool is_signed = false;
  double factor = 1.0;
  double offset = 0.0;
  double min = 0.0;
  double max = 0.0;
  // [min|max] in raw units, so the range check is exact integer arithmetic.
  // DBC writes [0|0] for "no range"; then has_range is false.
  bool has_range = false;
  int64_t raw_min = 0;
  int64_t raw_max = 0;
};

struct DbcMessage {
  uint32_t id = 0;  // without the extended-id flag
  bool extended = false;
  bool fd = false;  // BA_ "VFrameFormat" StandardCAN_FD / ExtendedCAN_FD
  std::string name;
  int length = 0;  // bytes
  std::vector<DbcSignal> signals;

  const DbcSignal* find_signal(std::string_view signal_name) const;
};

struct Dbc {
  std::vector<DbcMessage> messages;

  const DbcMessage* find_message(std::string_view message_name) const;
};

struct DbcParseResult {
  std::optional<Dbc> dbc;
  std::string error;  // "line N: what", empty on success
};

// Reads BO_, SG_ and BA_ "VFrameFormat" lines; everything else is skipped.
// Multiplexed signals, signals outside their message and floats are errors.
DbcParseResult parse_dbc(std::string_view text);
DbcParseResult load_dbc(const std::string& path);

// The raw (unscaled, sign-extended) value of `signal` in `data`. The caller
// guarantees data.size() >= the message length the signal was checked against.
int64_t dbc_raw(const DbcSignal& signal, std::span<const uint8_t> data);
inline double dbc_physical(const DbcSignal& signal, int64_t raw) {
  return static_cast<double>(raw) * signal.factor + signal.offset;
}
inline bool dbc_in_range(const DbcSignal& signal, int64_t raw) {
  return !signal.has_range || (raw >= signal.raw_min && raw <= signal.raw_max);
}
// Writes the low `length` bits of raw into data (the inverse of dbc_raw), for
// encoders and tests.
void dbc_put_raw(const DbcSignal& signal, int64_t raw, std::span<uint8_t> data);
// Raw value for a physical one, rounded to the nearest step.
int64_t dbc_raw_of(const DbcSignal& signal, double physical);

}  // namespace i2x::io
