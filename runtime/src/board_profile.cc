#include "i2x/runtime/board_profile.h"

#include "i2x/payload/prediction_encoder.h"

#define TOML_HEADER_ONLY 1
#define TOML_EXCEPTIONS 0
#include <toml++/toml.h>

namespace i2x::runtime {
namespace {

struct Reader {
  const toml::table& root;
  const std::string& path;
  std::string* error;

  bool fail(const std::string& key, const std::string& why) {
    *error = path + ": " + key + ": " + why;
    return false;
  }

  bool text(const char* section, const char* key, std::string* out, bool required) {
    const auto node = root[section][key];
    const std::string name = std::string(section) + "." + key;
    if (!node) return required ? fail(name, "missing") : true;
    const auto value = node.value<std::string>();
    if (!value) return fail(name, "must be a string");
    *out = *value;
    return true;
  }

  bool integer(const char* section, const char* key, int lo, int hi, int* out,
               bool required = true) {
    int64_t wide = *out;
    if (!integer64(section, key, lo, hi, &wide, required)) return false;
    *out = static_cast<int>(wide);
    return true;
  }

  bool integer64(const char* section, const char* key, int64_t lo, int64_t hi, int64_t* out,
                 bool required) {
    const auto node = root[section][key];
    const std::string name = std::string(section) + "." + key;
    if (!node) return required ? fail(name, "missing") : true;
    const auto value = node.value<int64_t>();
    if (!value || !node.is_integer()) return fail(name, "must be an integer");
    if (*value < lo || *value > hi) {
      return fail(name, std::to_string(*value) + " outside [" + std::to_string(lo) + ", " +
                            std::to_string(hi) + "]");
    }
    *out = *value;
    return true;
  }

  // The optional [radio] section; every key has a default.
  bool radio(RadioProfile* out) {
    if (!text("radio", "type", &out->type, false) ||
        !integer64("radio", "psid", 0, 0xEFFFFFFF, &out->psid, false) ||
        !integer("radio", "channel", 172, 184, &out->channel, false) ||
        !integer("radio", "priority", 0, 7, &out->priority, false) ||
        !text("radio", "tx_mode", &out->tx_mode, false)) {
      return false;
    }
    if (out->tx_mode != "CONT" && out->tx_mode != "ALT")
      return fail("radio.tx_mode", "'" + out->tx_mode + "' is neither \"CONT\" nor \"ALT\"");
    return true;
  }
};

}  // namespace

bool load_board_profile(const std::string& path, BoardProfile* profile, std::string* error) {
  toml::parse_result parsed = toml::parse_file(path);
  if (!parsed) {
    const auto& e = parsed.error();
    *error =
        path + ":" + std::to_string(e.source().begin.line) + ": " + std::string(e.description());
    return false;
  }
  Reader r{parsed.table(), path, error};
  BoardProfile p;
  std::string numeric;
  if (!r.text("board", "name", &p.name, true) || !r.text("board", "arch", &p.arch, true) ||
      !r.text("board", "cpu_flags", &p.cpu_flags, false) ||
      !r.integer("model", "n_max", 1, 1024, &p.n_max) ||
      !r.text("model", "numeric", &numeric, true) ||
      !r.integer("model", "threads", 1, 16, &p.threads) ||
      !r.text("signal", "can_interface", &p.can_interface, true) ||
      !r.integer("v2x", "mtu", 256, static_cast<int>(payload::kMaxMtu), &p.mtu) ||
      !r.text("v2x", "coding", &p.payload_coding, false) ||
      !r.integer("v2x", "resolution_mm", 1, 1000, &p.payload_resolution_mm, false) ||
      !r.integer("cycle", "period_ms", 1, 10000, &p.period_ms) ||
      !r.integer("cycle", "deadline_ms", 1, 10000, &p.deadline_ms) || !r.radio(&p.radio)) {
    return false;
  }
  if (numeric == "float") {
    p.numeric = NumericPath::kFloat;
  } else if (numeric == "fixed") {
    p.numeric = NumericPath::kFixed;
  } else {
    return r.fail("model.numeric", "'" + numeric + "' is neither \"float\" nor \"fixed\"");
  }
  if (payload::PathCoding c; !payload::parse_path_coding(p.payload_coding, &c)) {
    return r.fail("v2x.coding", "'" + p.payload_coding + "' is neither \"curve\" nor \"modes\"");
  }
  if (p.deadline_ms > p.period_ms) {
    return r.fail("cycle.deadline_ms", "longer than cycle.period_ms");
  }
  *profile = p;
  return true;
}

}  // namespace i2x::runtime
