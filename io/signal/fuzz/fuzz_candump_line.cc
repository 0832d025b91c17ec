// Arbitrary bytes as a candump log: every line parses or is counted, and every
// frame handed on has a length its type can carry.
#include <cstdlib>
#include <string>

#include "i2x/io/candump.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace i2x::io;
  CandumpReplaySource replay(std::string(reinterpret_cast<const char*>(data), size),
                             ReplayPacing::kAsFastAsPossible, [] { return int64_t{0}; });
  CanFrame f;
  while (replay.read(&f) == ReadStatus::kFrame) {
    if (f.fd ? !is_valid_fd_length(f.length) : f.length > 8) std::abort();
    if (f.id > (f.extended || f.error ? 0x1FFFFFFFu : 0x7FFu)) std::abort();
  }
  uint64_t bad = 0;
  for (int i = 0; i < static_cast<int>(CandumpError::kCount); ++i)
    bad += replay.count(static_cast<CandumpError>(i));
  if (bad + replay.frames() > replay.line_number()) std::abort();
  return 0;
}
