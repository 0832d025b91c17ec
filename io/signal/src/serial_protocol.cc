#include "i2x/io/serial_protocol.h"

#include <boost/crc.hpp>
#include <cstring>

namespace i2x::io {

const char* to_string(SerialError error) {
  switch (error) {
    case SerialError::kBadCrc:
      return "bad_crc";
    case SerialError::kOversized:
      return "oversized";
    case SerialError::kTruncated:
      return "truncated";
    case SerialError::kGarbage:
      return "garbage_bytes";
    case SerialError::kSequenceGap:
      return "sequence_gap";
    case SerialError::kBadPayload:
      return "bad_payload";
    case SerialError::kBadRecord:
      return "bad_record";
    case SerialError::kCount:
      break;
  }
  return "none";
}

uint16_t serial_crc16(std::span<const uint8_t> bytes) {
  boost::crc_optimal<16, 0x1021, 0xFFFF, 0, false, false> crc;  // CRC-16/CCITT-FALSE
  crc.process_bytes(bytes.data(), bytes.size());
  return crc.checksum();
}

int encode_serial_frame(uint8_t sequence, std::span<const uint8_t> payload,
                        std::span<uint8_t> out) {
  const size_t total = kSerialHeaderSize + payload.size() + kSerialCrcSize;
  if (payload.size() > static_cast<size_t>(kSerialMaxPayload) || out.size() < total) return 0;
  out[0] = kSerialStartByte;
  out[1] = static_cast<uint8_t>(payload.size() >> 8);
  out[2] = static_cast<uint8_t>(payload.size() & 0xFF);
  out[3] = sequence;
  if (!payload.empty()) std::memcpy(out.data() + kSerialHeaderSize, payload.data(), payload.size());
  const uint16_t crc = serial_crc16(out.subspan(1, total - 1 - kSerialCrcSize));
  out[total - 2] = static_cast<uint8_t>(crc >> 8);
  out[total - 1] = static_cast<uint8_t>(crc & 0xFF);
  return static_cast<int>(total);
}

void SerialFramer::drop_front(size_t n) {
  std::memmove(buffer_.data(), buffer_.data() + n, size_ - n);
  size_ -= n;
}

int decode_serial_payload(const SignalCanCodec& codec, std::span<const uint8_t> payload,
                          int64_t time_ns, std::span<SignalGroupState> out,
                          SerialFramer* counters_owner) {
  const auto record = static_cast<size_t>(codec.record_size());
  if (record == 0 || payload.size() % record != 0) {
    counters_owner->note(SerialError::kBadPayload);
    return 0;
  }
  int written = 0;
  for (size_t offset = 0; offset < payload.size(); offset += record) {
    CanError error{};
    if (static_cast<size_t>(written) < out.size() &&
        codec.decode_record(payload.subspan(offset, record), time_ns,
                            &out[static_cast<size_t>(written)], &error)) {
      ++written;
    } else {
      counters_owner->note(SerialError::kBadRecord);
    }
  }
  return written;
}

}  // namespace i2x::io
