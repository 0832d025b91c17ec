#include "i2x/io/immediate_forward.h"

#include <algorithm>
#include <cstdio>

namespace i2x::io {
namespace {

constexpr std::string_view kPayloadKey = "Payload=";
constexpr std::string_view kPayloadEnd = "\n";
constexpr uint32_t kMaxPsid = 0xEFFFFFFF;  // the largest p-encoded (4-byte) PSID

bool is_type_char(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' ||
         c == '_';
}

}  // namespace

std::string validate(const ImmediateForwardConfig& c) {
  if (c.type.empty() || c.type.size() > 32 ||
      !std::all_of(c.type.begin(), c.type.end(), is_type_char))
    return "radio message type must be 1-32 letters, digits, '-' or '_': '" + c.type + "'";
  if (c.psid > kMaxPsid) return "radio PSID above 0xEFFFFFFF: " + std::to_string(c.psid);
  if (c.priority < 0 || c.priority > 7)
    return "radio priority must be 0..7: " + std::to_string(c.priority);
  if (c.tx_channel < 172 || c.tx_channel > 184)
    return "radio channel must be 172..184: " + std::to_string(c.tx_channel);
  if (c.tx_interval_ms < 0 || c.tx_interval_ms > 60000)
    return "radio TxInterval must be 0..60000 ms: " + std::to_string(c.tx_interval_ms);
  return {};
}

bool ImmediateForwardWriter::configure(const ImmediateForwardConfig& c, std::string* error) {
  const std::string problem = validate(c);
  if (!problem.empty()) {
    if (error) *error = problem;
    header_bytes_ = 0;
    return false;
  }
  const int n = std::snprintf(
      buffer_.data(), buffer_.size(),
      "Version=0.7\nType=%s\nPSID=0x%X\nPriority=%d\nTxMode=%s\nTxChannel=%d\nTxInterval=%d\n"
      "DeliveryStart=\nDeliveryStop=\nSignature=%s\nEncryption=False\n%.*s",
      c.type.c_str(), c.psid, c.priority, c.tx_mode == RadioTxMode::kContinuous ? "CONT" : "ALT",
      c.tx_channel, c.tx_interval_ms, c.signature ? "True" : "False",
      static_cast<int>(kPayloadKey.size()), kPayloadKey.data());
  header_bytes_ = static_cast<size_t>(n);  // < 300 bytes: validate() bounds every field
  return true;
}

size_t ImmediateForwardWriter::max_fragment_bytes() const {
  if (header_bytes_ == 0) return 0;
  return (kMaxMessageBytes - header_bytes_ - kPayloadEnd.size()) / 2;
}

std::string_view ImmediateForwardWriter::format(std::span<const uint8_t> fragment) {
  if (fragment.empty() || fragment.size() > max_fragment_bytes()) return {};
  static constexpr char kHex[] = "0123456789ABCDEF";
  char* out = buffer_.data() + header_bytes_;
  for (const uint8_t byte : fragment) {
    *out++ = kHex[byte >> 4];
    *out++ = kHex[byte & 0xF];
  }
  *out++ = '\n';
  return {buffer_.data(), static_cast<size_t>(out - buffer_.data())};
}

}  // namespace i2x::io
