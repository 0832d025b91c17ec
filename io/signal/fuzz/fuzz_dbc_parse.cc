// Arbitrary text as a DBC: the start-up parser must fail with a message, never
// crash, and whatever it accepts must decode any frame within bounds.
#include <array>
#include <cstdlib>
#include <string_view>

#include "i2x/io/dbc.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace i2x::io;
  const DbcParseResult r = parse_dbc(std::string_view(reinterpret_cast<const char*>(data), size));
  if (!r.dbc) {
    if (r.error.empty()) std::abort();
    return 0;
  }
  std::array<uint8_t, 64> frame{};
  frame.fill(0xA5);
  for (const DbcMessage& m : r.dbc->messages) {
    for (const DbcSignal& s : m.signals) {
      const int64_t raw = dbc_raw(s, std::span(frame).first(static_cast<size_t>(m.length)));
      (void)dbc_in_range(s, raw);
      dbc_put_raw(s, raw, std::span(frame).first(static_cast<size_t>(m.length)));
      if (dbc_raw(s, std::span(frame).first(static_cast<size_t>(m.length))) != raw) std::abort();
    }
  }
  return 0;
}
