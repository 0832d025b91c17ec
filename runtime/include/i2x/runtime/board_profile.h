// A board profile (boards/profiles/<name>.toml): what one RSU board runs.
// Read once at start-up.
#pragma once

#include <cstdint>
#include <string>

namespace i2x::runtime {

enum class NumericPath { kFloat, kFixed };

// The roadside radio that broadcasts the fragments (RSU 4.1 immediate forward,
// `--radio HOST:PORT`): the optional [radio] section.
struct RadioProfile {
  std::string type = "I2XPRED";  // the IFM's Type
  int64_t psid = 0x20407F;       // the service's PSID; a deployment sets its own
  int channel = 183;             // 172..184
  int priority = 7;              // 0..7
  std::string tx_mode = "CONT";  // "CONT" or "ALT"
};

struct BoardProfile {
  std::string name;
  std::string arch;
  std::string cpu_flags;
  int n_max = 256;
  NumericPath numeric = NumericPath::kFloat;
  int threads = 1;
  std::string can_interface = "can0";
  int mtu = 1200;
  std::string payload_coding = "curve";  // [v2x] coding: "curve" or "modes" (io/payload)
  int payload_resolution_mm = 100;       // [v2x] resolution_mm, 1..1000
  int period_ms = 100;
  int deadline_ms = 100;
  RadioProfile radio;
};

// Parses the profile at `path`. On failure returns false and says in `error`
// which file, key and value were wrong. Limits: n_max 1..1024, threads 1..16,
// mtu 256..65507 (a UDP datagram), 1 <= deadline_ms <= period_ms <= 10000;
// radio: psid 0..0xEFFFFFFF, channel 172..184, priority 0..7, tx_mode CONT|ALT.
bool load_board_profile(const std::string& path, BoardProfile* profile, std::string* error);

}  // namespace i2x::runtime
