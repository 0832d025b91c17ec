#include "i2x/runtime/signal_heads.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <utility>

namespace i2x::runtime {
namespace {

// Map coordinates are metres from the intersection: beyond 100 km is garbage.
constexpr double kMaxCoordinateM = 1e5;

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) {
    while (!cell.empty() && (cell.back() == '\r' || cell.back() == ' ')) cell.pop_back();
    while (!cell.empty() && cell.front() == ' ') cell.erase(cell.begin());
    cells.push_back(cell);
  }
  if (!line.empty() && line.back() == ',') cells.emplace_back();
  return cells;
}

std::string upper(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return s;
}

// sim/i2xsim/scene.py SIGNAL_MOVE_NAMES.
int signal_move_of(const std::string& name) {
  static const char* kNames[] = {"UNKNOWN", "STRAIGHT",   "LEFT",   "RIGHT",
                                 "UTURN",   "PEDESTRIAN", "BICYCLE"};
  const std::string u = upper(name);
  for (int m = 0; m < 7; ++m) {
    if (u == kNames[m]) return m;
  }
  if (u == "NONE") return 0;
  if (u == "U_TURN") return 4;
  return -1;
}

int color_of_name(const std::string& name) {
  const std::string u = upper(name);
  if (u == "UNKNOWN") return 0;
  if (u == "RED") return 1;
  if (u == "YELLOW") return 2;
  if (u == "GREEN") return 3;
  return -1;
}

// Red -> green -> yellow -> red (io::SignalColor numbering).
uint8_t next_color(uint8_t c) {
  switch (c) {
    case 1:
      return 3;
    case 3:
      return 2;
    case 2:
      return 1;
    default:
      return 0;
  }
}

}  // namespace

bool load_signal_heads_csv(const std::string& path, const SceneMap& map, SignalHeadTable* table,
                           std::string* error) {
  std::ifstream in(path);
  if (!in) {
    *error = path + ": cannot open the traffic-light CSV";
    return false;
  }
  std::string line;
  if (!std::getline(in, line)) {
    *error = path + ":1: empty file";
    return false;
  }
  const std::vector<std::string> header = split_csv(line);
  std::map<std::string, size_t> col;
  for (size_t i = 0; i < header.size(); ++i) col[header[i]] = i;
  for (const char* need : {"timestamp", "x", "y", "direction", "lane_id", "color_1", "remain_1",
                           "color_2", "remain_2", "color_3", "remain_3"}) {
    if (!col.count(need)) {
      *error = path + ":1: missing column " + need;
      return false;
    }
  }
  SignalHeadTable t;
  std::map<std::pair<std::string, int>, size_t> index;
  std::string first_timestamp;
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \r\n") == std::string::npos) continue;
    const std::string where = path + ":" + std::to_string(line_no) + ": ";
    const std::vector<std::string> cells = split_csv(line);
    // A site's static configuration: a bad row is refused, never skipped,
    // since a missing head would shift every later head's light slot.
    if (cells.size() != header.size()) {
      *error = where + std::to_string(cells.size()) + " cells, the header has " +
               std::to_string(header.size());
      return false;
    }
    const auto cell = [&](const char* name) { return cells[col[name]]; };
    const int move = signal_move_of(cell("direction"));
    if (move < 0) {
      *error = where + "unknown direction '" + cell("direction") + "'";
      return false;
    }
    const auto key = std::make_pair(cell("lane_id"), move);
    const bool first_frame = first_timestamp.empty() || cell("timestamp") == first_timestamp;
    if (first_timestamp.empty()) first_timestamp = cell("timestamp");
    auto it = index.find(key);
    if (it == index.end()) {
      SignalHead h;
      // v2xseq.load_lights keeps positions as float32 of the parsed float64.
      for (const auto& [name, out] : {std::pair{"x", &h.x}, std::pair{"y", &h.y}}) {
        const std::string text = cell(name);
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (text.empty() || *end != '\0' || !std::isfinite(v) || std::fabs(v) > kMaxCoordinateM) {
          *error = where + name + " '" + text + "' is not a finite map coordinate";
          return false;
        }
        *out = static_cast<float>(v);
      }
      h.direction = move;
      h.lane_id = key.first;
      for (const MapLane& lane : map.lanes) {
        if (!lane.is_intersection || lane.turn_direction != move || lane.signal_group <= 0)
          continue;
        if (std::find(lane.predecessors.begin(), lane.predecessors.end(), h.lane_id) !=
            lane.predecessors.end()) {
          h.signal_group = lane.signal_group;
          break;
        }
      }
      it = index.emplace(key, t.heads.size()).first;
      t.heads.push_back(h);
      t.nominal_s.push_back({-1.0f, -1.0f, -1.0f, -1.0f});
    }
    if (!first_frame) continue;
    // The first rows: the full durations of the next two colours.
    for (const auto& [c, r] :
         {std::pair{"color_2", "remain_2"}, std::pair{"color_3", "remain_3"}}) {
      const int colour = color_of_name(cell(c));
      const float seconds = std::strtof(cell(r).c_str(), nullptr);
      if (colour > 0 && std::isfinite(seconds) && seconds > 0.0f) {
        t.nominal_s[it->second][static_cast<size_t>(colour)] = seconds;
      }
    }
  }
  if (t.heads.empty()) {
    *error = path + ": no signal-head rows (only a header): give the site's traffic-light CSV";
    return false;
  }
  *table = std::move(t);
  return true;
}

SignalHeadStates::SignalHeadStates(const SignalHeadTable& table, float light_horizon_s)
    : lights_(table.heads.size()), nominal_s_(table.nominal_s), horizon_s_(light_horizon_s) {
  for (const SignalHead& h : table.heads) group_.push_back(h.signal_group);
  for (auto& g : learned_s_) g = {-1.0f, -1.0f, -1.0f, -1.0f};
}

void SignalHeadStates::update(const io::SignalSnapshot& snapshot) {
  // Learn each group's colour durations from the first cycle a colour shows.
  for (size_t g = 0; g < io::kMaxSignalGroups; ++g) {
    const io::SignalGroupState& s = snapshot.groups[g];
    const auto colour = static_cast<uint8_t>(s.color);
    if (snapshot.controller_stale || s.group_id == 0 || colour == 0) {
      last_color_[g] = 0;
      continue;
    }
    if (last_color_[g] != 0 && last_color_[g] != colour && s.likely_end_s > 0.0f) {
      learned_s_[g][colour] = s.likely_end_s;
      ++counters_.durations_learned;
    }
    last_color_[g] = colour;
  }
  for (size_t h = 0; h < lights_.size(); ++h) {
    HeadLight& out = lights_[h];
    out = HeadLight{};
    const int group = group_[h];
    if (snapshot.controller_stale || group < 1 || group > io::kMaxSignalGroups) {
      ++counters_.heads_unknown;
      continue;
    }
    const io::SignalGroupState& s = snapshot.groups[static_cast<size_t>(group - 1)];
    const auto c0 = static_cast<uint8_t>(s.color);
    if (s.group_id == 0 || c0 == 0 || !(s.likely_end_s >= 0.0f)) {
      ++counters_.heads_unknown;
      continue;
    }
    const uint8_t c1 = next_color(c0);
    const uint8_t c2 = next_color(c1);
    float r1 = learned_s_[static_cast<size_t>(group - 1)][c1];
    if (!(r1 > 0.0f)) r1 = nominal_s_[h][c1];
    if (!(r1 > 0.0f)) {
      r1 = horizon_s_;
      ++counters_.next_duration_unknown;
    }
    float r2 = learned_s_[static_cast<size_t>(group - 1)][c2];
    if (!(r2 > 0.0f)) r2 = nominal_s_[h][c2];
    if (!(r2 > 0.0f)) r2 = horizon_s_;
    out.color = {c0, c1, c2};
    out.remaining = {s.likely_end_s, r1, r2};
  }
}

}  // namespace i2x::runtime
