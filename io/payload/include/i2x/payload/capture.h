// Payload capture files and their decoding into JSON lines (for i2x-inspect).
//
// Capture format: a sequence of records, each a u32 little-endian byte count
// followed by that many bytes of one datagram, exactly as sent or received.
// No file header, so captures concatenate.
#pragma once

#include <cstdint>
#include <cstdio>
#include <iosfwd>
#include <span>
#include <string>

#include "i2x/payload/prediction_receiver.h"

namespace i2x::payload {

class CaptureWriter {
 public:
  CaptureWriter() = default;
  ~CaptureWriter();
  CaptureWriter(const CaptureWriter&) = delete;
  CaptureWriter& operator=(const CaptureWriter&) = delete;

  bool open(const std::string& path, std::string* error);
  bool write(std::span<const uint8_t> record);
  void close();

 private:
  std::FILE* file_ = nullptr;
};

struct CaptureStats {
  uint64_t records = 0;
  uint64_t accepted = 0;        // verified fragments
  uint64_t rejected = 0;        // records that failed verification
  bool truncated_tail = false;  // the file ended inside a record
};

// One JSON object for one datagram: its verification status and, when it
// verified, every field of the fragment with points in metres.
std::string fragment_to_json(std::span<const uint8_t> bytes, uint64_t record_index,
                             FragmentStatus* status = nullptr);

// Writes one JSON line per record to `out`; a truncated final record gets an
// error line of its own. False (with `error`) only when the file cannot be read.
bool decode_capture_to_json_lines(const std::string& path, std::ostream& out, CaptureStats* stats,
                                  std::string* error);

}  // namespace i2x::payload
