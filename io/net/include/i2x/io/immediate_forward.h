// The hand-off to a standard roadside radio: each payload fragment as the
// USDOT RSU Specification 4.1 immediate-forward message (IFM), the text form a
// radio takes over UDP (port 1516 by default) and broadcasts unchanged as a WSM,
// as V2X-Hub's Immediate Forward plugin sends it:
//
//   Version=0.7\n Type=<name>\n PSID=0x<hex>\n Priority=<0..7>\n TxMode=CONT|ALT\n
//   TxChannel=<n>\n TxInterval=<ms>\n DeliveryStart=\n DeliveryStop=\n
//   Signature=True|False\n Encryption=False\n Payload=<upper-case hex>\n
//
// (one field a line, no spaces). The message is written into a buffer the
// writer owns: no heap, so it runs inside the cycle. A message that would be
// longer than the radio accepts is never sent; the caller counts it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace i2x::io {

enum class RadioTxMode { kContinuous, kAlternating };  // "CONT": one channel; "ALT": CCH/SCH

struct ImmediateForwardConfig {
  std::string type = "I2XPRED";  // the message type name the radio logs (letters, digits, '-')
  uint32_t psid = 0x20407F;      // the service's PSID (IEEE 1609.12); a deployment sets its own
  int priority = 7;              // 0..7
  RadioTxMode tx_mode = RadioTxMode::kContinuous;
  int tx_channel = 183;    // 172..184 (DSRC 172-184, C-V2X 183)
  int tx_interval_ms = 0;  // 0: send once (immediate forward), as V2X-Hub does
  bool signature = false;  // ask the radio to sign (it holds the certificates)
};

// Empty when the configuration is usable; otherwise says which field is wrong.
std::string validate(const ImmediateForwardConfig& config);

class ImmediateForwardWriter {
 public:
  // Radios take one IFM per UDP datagram; 4096 bytes holds a 1,900-byte
  // fragment (its hex is twice that) with the header.
  static constexpr size_t kMaxMessageBytes = 4096;

  // `config` must validate (checked: false and the reason in *error otherwise).
  bool configure(const ImmediateForwardConfig& config, std::string* error);

  // The message for one fragment, valid until the next call; empty when the
  // fragment is empty or the message would exceed kMaxMessageBytes.
  std::string_view format(std::span<const uint8_t> fragment);

  // The largest fragment format() accepts with this configuration.
  size_t max_fragment_bytes() const;

 private:
  std::array<char, kMaxMessageBytes> buffer_{};
  size_t header_bytes_ = 0;  // everything before the payload's hex, formatted once
};

}  // namespace i2x::io
