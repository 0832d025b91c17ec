// The framed binary protocol of controllers on RS-232/485:
//
//   0xA5 | length (u16, big-endian) | sequence (u8) | payload | CRC-16 (big-endian)
//
// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over length, sequence and
// payload. The payload is a run of signal-group records in the DBC's SG_STATE
// layout (io/signal_controller.dbc), so CAN and serial share one description.
// The framer resynchronises byte by byte: a bad frame costs only itself.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <span>

#include "i2x/io/signal_can_codec.h"

namespace i2x::io {

inline constexpr uint8_t kSerialStartByte = 0xA5;
inline constexpr int kSerialHeaderSize = 4;  // start, length (2), sequence
inline constexpr int kSerialCrcSize = 2;
inline constexpr int kSerialMaxPayload = 256;  // 32 groups of 8 bytes
inline constexpr int kSerialMaxFrame = kSerialHeaderSize + kSerialMaxPayload + kSerialCrcSize;

enum class SerialError : uint8_t {
  kBadCrc,
  kOversized,    // length field above kSerialMaxPayload
  kTruncated,    // a frame cut off by end of stream or reconnect
  kGarbage,      // bytes outside any frame (counted per byte)
  kSequenceGap,  // frames missing between two received ones (counted per gap)
  kBadPayload,   // payload not a whole number of records
  kBadRecord,    // a record out of the DBC's ranges (counted per record)
  kCount,
};
const char* to_string(SerialError error);

uint16_t serial_crc16(std::span<const uint8_t> bytes);

// Writes one frame into out (at least header + payload + CRC bytes); returns
// its size, or 0 when the payload is too long or out too short.
int encode_serial_frame(uint8_t sequence, std::span<const uint8_t> payload, std::span<uint8_t> out);

class SerialFramer {
 public:
  // Calls on_frame(sequence, payload) for every valid frame in `bytes`; the
  // payload view lives until the callback returns.
  template <typename OnFrame>
  void feed(std::span<const uint8_t> bytes, OnFrame&& on_frame);
  // The stream ended (reconnect, EOF): a pending partial frame is dropped and
  // counted, and any whole frame behind its start byte is still delivered.
  template <typename OnFrame>
  void flush(OnFrame&& on_frame);

  uint64_t count(SerialError error) const { return errors_[static_cast<size_t>(error)]; }
  uint64_t frames() const { return frames_; }
  size_t pending_bytes() const { return size_; }
  // For layers above the framing (payload decoding) to count in one place.
  void note(SerialError e, uint64_t n = 1) { errors_[static_cast<size_t>(e)] += n; }

 private:
  template <typename OnFrame>
  void process(OnFrame& on_frame);
  void drop_front(size_t n);

  std::array<uint8_t, kSerialMaxFrame> buffer_{};
  size_t size_ = 0;
  bool have_sequence_ = false;
  uint8_t last_sequence_ = 0;
  uint64_t frames_ = 0;
  std::array<uint64_t, static_cast<size_t>(SerialError::kCount)> errors_{};
};

// Decodes a frame's payload into group states; returns how many were written
// to out. Bad records are skipped and counted (kBadRecord) on *counters_owner.
int decode_serial_payload(const SignalCanCodec& codec, std::span<const uint8_t> payload,
                          int64_t time_ns, std::span<SignalGroupState> out,
                          SerialFramer* counters_owner);

// --- implementation of the templates -------------------------------------

template <typename OnFrame>
void SerialFramer::feed(std::span<const uint8_t> bytes, OnFrame&& on_frame) {
  while (!bytes.empty()) {
    // process() always leaves less than one whole frame, so there is room.
    const size_t n = std::min(bytes.size(), buffer_.size() - size_);
    std::copy_n(bytes.begin(), n, buffer_.begin() + static_cast<std::ptrdiff_t>(size_));
    size_ += n;
    bytes = bytes.subspan(n);
    process(on_frame);
  }
}

template <typename OnFrame>
void SerialFramer::flush(OnFrame&& on_frame) {
  process(on_frame);
  while (size_ > 0) {
    note(SerialError::kTruncated);
    drop_front(1);  // the start byte of the cut frame; rescan what follows
    process(on_frame);
  }
  have_sequence_ = false;  // a new connection may start anywhere
}

template <typename OnFrame>
void SerialFramer::process(OnFrame& on_frame) {
  while (size_ > 0) {
    if (buffer_[0] != kSerialStartByte) {
      size_t skip = 1;
      while (skip < size_ && buffer_[skip] != kSerialStartByte) ++skip;
      note(SerialError::kGarbage, skip);
      drop_front(skip);
      continue;
    }
    if (size_ < static_cast<size_t>(kSerialHeaderSize)) return;
    const size_t length = static_cast<size_t>(buffer_[1]) << 8 | buffer_[2];
    if (length > static_cast<size_t>(kSerialMaxPayload)) {
      note(SerialError::kOversized);
      drop_front(1);
      continue;
    }
    const size_t total = kSerialHeaderSize + length + kSerialCrcSize;
    if (size_ < total) return;
    const uint16_t crc = static_cast<uint16_t>(buffer_[total - 2] << 8 | buffer_[total - 1]);
    if (serial_crc16({buffer_.data() + 1, total - 1 - kSerialCrcSize}) != crc) {
      note(SerialError::kBadCrc);
      drop_front(1);
      continue;
    }
    const uint8_t sequence = buffer_[3];
    if (have_sequence_ && sequence != static_cast<uint8_t>(last_sequence_ + 1))
      note(SerialError::kSequenceGap);
    have_sequence_ = true;
    last_sequence_ = sequence;
    ++frames_;
    on_frame(sequence, std::span<const uint8_t>(buffer_.data() + kSerialHeaderSize, length));
    drop_front(total);
  }
}

}  // namespace i2x::io
