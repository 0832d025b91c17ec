#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "i2x/io/tscbm.h"

namespace i2x::io {
namespace {

using nlohmann::json;

bool small_uint(const json& entry, const char* key, int max, uint8_t* out, std::string* error,
                size_t index) {
  const auto it = entry.find(key);
  if (it == entry.end() || !it->is_number_unsigned() || it->get<uint64_t>() > uint64_t(max)) {
    *error = "TSCBM mapping entry " + std::to_string(index) + ": \"" + key +
             "\" must be an integer 0.." + std::to_string(max);
    return false;
  }
  *out = static_cast<uint8_t>(it->get<uint64_t>());
  return true;
}

}  // namespace

bool parse_tscbm_mapping(std::string_view json_text, std::vector<TscbmMapping>* mapping,
                         std::string* error) {
  const json doc = json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_array()) {
    *error = "TSCBM mapping must be a JSON array of objects";
    return false;
  }
  constexpr std::pair<const char*, TscbmOutput> kOutputs[] = {
      {"vehicle", TscbmOutput::kVehiclePhase},
      {"pedestrian", TscbmOutput::kPedestrianPhase},
      {"overlap", TscbmOutput::kOverlap}};
  constexpr const char* kMovements[] = {"unknown", "straight",   "left",   "right",
                                        "uturn",   "pedestrian", "bicycle"};
  mapping->clear();
  for (size_t i = 0; i < doc.size(); ++i) {
    const json& entry = doc[i];
    if (!entry.is_object()) {
      *error = "TSCBM mapping entry " + std::to_string(i) + " is not an object";
      return false;
    }
    TscbmMapping m;
    if (!small_uint(entry, "phase", kTscbmPhases, &m.number, error, i) ||
        !small_uint(entry, "group", kMaxSignalGroups, &m.group_id, error, i))
      return false;
    auto text_field = [&](const char* key, std::string* out) {
      const auto it = entry.find(key);
      if (it == entry.end()) return true;
      if (!it->is_string()) return false;
      *out = it->get<std::string>();
      return true;
    };
    std::string output = "vehicle", movement = "unknown";
    if (!text_field("output", &output) || !text_field("movement", &movement)) {
      *error = "TSCBM mapping entry " + std::to_string(i) + ": output/movement must be strings";
      return false;
    }
    bool found = false;
    for (const auto& [name, value] : kOutputs)
      if (output == name) m.output = value, found = true;
    if (!found) {
      *error = "TSCBM mapping entry " + std::to_string(i) + ": unknown output \"" + output + "\"";
      return false;
    }
    found = false;
    for (size_t k = 0; k < std::size(kMovements); ++k)
      if (movement == kMovements[k]) m.movement = static_cast<Movement>(k), found = true;
    if (!found) {
      *error =
          "TSCBM mapping entry " + std::to_string(i) + ": unknown movement \"" + movement + "\"";
      return false;
    }
    if (const auto it = entry.find("permissive"); it != entry.end()) {
      if (!it->is_boolean()) {
        *error = "TSCBM mapping entry " + std::to_string(i) + ": permissive must be true/false";
        return false;
      }
      m.permissive = it->get<bool>();
    }
    mapping->push_back(m);
  }
  // Ranges and duplicates are the decoder's start-up checks; run them here too.
  return TscbmDecoder::create(*mapping, error).has_value();
}

bool load_tscbm_mapping(const std::string& path, std::vector<TscbmMapping>* mapping,
                        std::string* error) {
  std::ifstream file(path);
  if (!file) {
    *error = "cannot open TSCBM mapping " + path;
    return false;
  }
  std::ostringstream text;
  text << file.rdbuf();
  if (parse_tscbm_mapping(text.str(), mapping, error)) return true;
  *error = path + ": " + *error;
  return false;
}

}  // namespace i2x::io
