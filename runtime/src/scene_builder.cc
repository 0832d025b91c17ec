// Built with -ffp-contract=off (runtime/CMakeLists.txt): see scene_builder.h.
#include "i2x/runtime/scene_builder.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

namespace i2x::runtime {
namespace {

using nlohmann::json;

constexpr int kNumMoves = 5;
constexpr int kNumAgentTypes = 6;
constexpr int kEdge = 6;
// Lane-graph topology slots (PREPROCESSING.md map stage 4): predecessor,
// successor, left neighbour, right neighbour.
constexpr int kTopologySlots = 4;

// The polar edge of PREPROCESSING.md, float32 throughout.
struct Geo {
  float dist_scale, dt_scale;
};

inline void polar_edge(float qx, float qy, float qh, float kx, float ky, float kh, float dt,
                       const Geo& g, float* out) {
  const float dx = kx - qx;
  const float dy = ky - qy;
  const float c = std::cos(qh);
  const float s = std::sin(qh);
  const float lx = c * dx + s * dy;
  const float ly = c * dy - s * dx;
  const float dist = std::sqrt(dx * dx + dy * dy);
  const bool apart = dist > 1e-6f;
  const float rel = kh - qh;
  out[0] = dist / g.dist_scale;
  out[1] = apart ? lx / dist : 1.0f;
  out[2] = apart ? ly / dist : 0.0f;
  out[3] = std::cos(rel);
  out[4] = std::sin(rel);
  out[5] = dt / g.dt_scale;
}

// The k smallest (distance, index) pairs, ascending; indices are offered in
// ascending order, so an equal distance never displaces an earlier index.
struct TopK {
  int k = 0;
  int count = 0;
  std::array<float, 64> d{};
  std::array<int, 64> i{};
  void reset(int capacity) {
    k = capacity;
    count = 0;
  }
  void offer(float dist, int index) {
    if (k == 0) return;  // every lane-graph slot may be a topology slot
    if (count == k && !(dist < d[static_cast<size_t>(count - 1)])) return;
    int p = count == k ? count - 1 : count;
    while (p > 0 && d[static_cast<size_t>(p - 1)] > dist) {
      d[static_cast<size_t>(p)] = d[static_cast<size_t>(p - 1)];
      i[static_cast<size_t>(p)] = i[static_cast<size_t>(p - 1)];
      --p;
    }
    d[static_cast<size_t>(p)] = dist;
    i[static_cast<size_t>(p)] = index;
    if (count < k) ++count;
  }
};

bool get_int(const json& j, const char* key, int* out, std::string* error) {
  if (!j.contains(key) || !j[key].is_number_integer()) {
    *error = std::string("model card: sizes.") + key + " missing or not an integer";
    return false;
  }
  *out = j[key].get<int>();
  return true;
}

bool get_double(const json& j, const char* key, double* out, std::string* error) {
  if (!j.contains(key) || !j[key].is_number()) {
    *error = std::string("model card: constants.") + key + " missing or not a number";
    return false;
  }
  *out = j[key].get<double>();
  return true;
}

int move_of_name(std::string name, bool* ok) {
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  static const char* kNames[] = {"UNKNOWN", "STRAIGHT", "LEFT", "RIGHT", "UTURN"};
  *ok = true;
  for (int m = 0; m < kNumMoves; ++m) {
    if (name == kNames[m]) return m;
  }
  if (name == "NONE") return 0;
  if (name == "U_TURN") return 4;
  *ok = false;
  return 0;
}

// [[x, y], ...] or V2X-Seq's string "[(x, y), ...]": the numbers in order.
bool read_centerline(const json& value, std::vector<std::array<double, 2>>* out) {
  std::vector<double> numbers;
  if (value.is_string()) {
    const std::string text = value.get<std::string>();
    const char* p = text.c_str();
    while (*p) {
      if ((*p >= '0' && *p <= '9') || *p == '-' || *p == '+' || *p == '.') {
        char* end = nullptr;
        const double v = std::strtod(p, &end);
        if (end == p) return false;
        numbers.push_back(v);
        p = end;
      } else {
        ++p;
      }
    }
    if (numbers.size() % 2 != 0) return false;
  } else if (value.is_array()) {
    for (const auto& point : value) {
      if (!point.is_array() || point.size() < 2 || !point[0].is_number() || !point[1].is_number()) {
        return false;
      }
      numbers.push_back(point[0].get<double>());
      numbers.push_back(point[1].get<double>());
    }
  } else {
    return false;
  }
  for (size_t n = 0; n + 1 < numbers.size(); n += 2) {
    // mapjson.py keeps centerlines as float32.
    const auto x = static_cast<double>(static_cast<float>(numbers[n]));
    const auto y = static_cast<double>(static_cast<float>(numbers[n + 1]));
    if (!std::isfinite(x) || !std::isfinite(y)) return false;
    out->push_back({x, y});
  }
  return out->size() >= 2;
}

struct Piece {
  double sx, sy, ex, ey, length;
};

// preprocess._cut_polyline: equal arc-length pieces, float64, numpy's
// linspace and interp step for step.
void cut_polyline(const std::vector<std::array<double, 2>>& pts, double max_len,
                  std::vector<Piece>* out) {
  const size_t p = pts.size();
  if (p < 2) return;
  std::vector<double> cum(p, 0.0);
  for (size_t i = 1; i < p; ++i) {
    const double dx = pts[i][0] - pts[i - 1][0];
    const double dy = pts[i][1] - pts[i - 1][1];
    cum[i] = cum[i - 1] + std::sqrt(dx * dx + dy * dy);
  }
  const double total = cum[p - 1];
  if (!(total > 0.0) || !std::isfinite(total)) return;  // build_map refused such lanes
  const int n = std::max(1, static_cast<int>(std::ceil(total / max_len - 1e-9)));
  const double step = total / n;
  const auto interp = [&](double x, int axis) {
    // np.interp: j with cum[j] <= x < cum[j + 1]; exact knots return theirs.
    if (x >= cum[p - 1]) return pts[p - 1][static_cast<size_t>(axis)];
    if (x <= cum[0]) return pts[0][static_cast<size_t>(axis)];
    const size_t j =
        static_cast<size_t>(std::upper_bound(cum.begin(), cum.end(), x) - cum.begin()) - 1;
    if (x == cum[j]) return pts[j][static_cast<size_t>(axis)];
    const double fa = pts[j][static_cast<size_t>(axis)];
    const double fb = pts[j + 1][static_cast<size_t>(axis)];
    const double slope = (fb - fa) / (cum[j + 1] - cum[j]);
    return slope * (x - cum[j]) + fa;
  };
  std::vector<double> at(static_cast<size_t>(n) + 1);
  for (int i = 0; i <= n; ++i) at[static_cast<size_t>(i)] = static_cast<double>(i) * step + 0.0;
  at[static_cast<size_t>(n)] = total;
  for (int i = 0; i < n; ++i) {
    const double a = at[static_cast<size_t>(i)], b = at[static_cast<size_t>(i) + 1];
    out->push_back({interp(a, 0), interp(a, 1), interp(b, 0), interp(b, 1), total / n});
  }
}

// A lane's centerline must be finite and shorter than kMaxLaneLengthM: a NaN
// or an absurd coordinate (a map from another tool, a unit error) is a clear
// error at start-up, not pieces cut from garbage.
constexpr double kMaxLaneLengthM = 100'000.0;

bool valid_lane_geometry(const SceneMap& map, double segment_length_m, std::string* error) {
  for (const MapLane& lane : map.lanes) {
    double length = 0.0;
    for (size_t i = 0; i < lane.centerline.size(); ++i) {
      const auto& q = lane.centerline[i];
      if (!std::isfinite(q[0]) || !std::isfinite(q[1])) {
        *error = "map: lane '" + lane.id + "' point " + std::to_string(i) + " is not finite";
        return false;
      }
      if (i > 0)
        length += std::hypot(q[0] - lane.centerline[i - 1][0], q[1] - lane.centerline[i - 1][1]);
    }
    if (!(length <= kMaxLaneLengthM) || length / segment_length_m > 1e6) {
      *error = "map: lane '" + lane.id + "' is " + std::to_string(length) + " m long (at most " +
               std::to_string(kMaxLaneLengthM) + " m)";
      return false;
    }
  }
  return true;
}

double heading_near(const std::vector<std::array<double, 2>>& pts, double wx, double wy) {
  if (pts.size() < 2) return 0.0;
  size_t best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < pts.size(); ++i) {
    const double dx = pts[i][0] - wx, dy = pts[i][1] - wy;
    const double d = std::sqrt(dx * dx + dy * dy);
    if (d < best_d) {
      best_d = d;
      best = i;
    }
  }
  best = std::min(best, pts.size() - 2);
  return std::atan2(pts[best + 1][1] - pts[best][1], pts[best + 1][0] - pts[best][0]);
}

}  // namespace

bool load_model_card(const std::string& path, ModelCard* card, std::string* error) {
  std::ifstream in(path);
  if (!in) {
    *error = path + ": cannot open the model card";
    return false;
  }
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {
    *error = path + ": not JSON: " + e.what();
    return false;
  }
  if (!j.contains("sizes") || !j.contains("constants")) {
    *error = path + ": no sizes or constants";
    return false;
  }
  ModelCard c;
  c.name = j.value("name", std::string("model"));
  const json& s = j["sizes"];
  SceneSizes& z = c.sizes;
  const std::pair<const char*, int*> sizes[] = {{"N_max", &z.n_max},
                                                {"T_h", &z.t_h},
                                                {"T_f", &z.t_f},
                                                {"K", &z.k},
                                                {"k_agents", &z.k_agents},
                                                {"k_lanes", &z.k_lanes},
                                                {"L_max", &z.l_max},
                                                {"lanes_count", &z.lanes_count},
                                                {"k_lane_lane", &z.k_lane_lane},
                                                {"agent_features", &z.agent_features},
                                                {"edge_features", &z.edge_features},
                                                {"lane_features", &z.lane_features}};
  for (const auto& [key, out] : sizes) {
    if (!get_int(s, key, out, error)) {
      *error = path + ": " + *error;
      return false;
    }
  }
  // Optional: cards before issue 16 have no topology slots.
  if (s.contains("lane_topology_slots") &&
      !get_int(s, "lane_topology_slots", &z.lane_topology_slots, error)) {
    *error = path + ": " + *error;
    return false;
  }
  const json& k = j["constants"];
  SceneConstants& q = c.constants;
  const std::pair<const char*, double*> constants[] = {
      {"dt_s", &q.dt_s},
      {"radius_m", &q.radius_m},
      {"lane_radius_m", &q.lane_radius_m},
      {"segment_length_m", &q.segment_length_m},
      {"dist_scale_m", &q.dist_scale_m},
      {"dt_scale_s", &q.dt_scale_s},
      {"speed_scale_mps", &q.speed_scale_mps},
      {"length_scale_m", &q.length_scale_m},
      {"width_scale_m", &q.width_scale_m},
      {"step_scale_m", &q.step_scale_m},
      {"still_speed_mps", &q.still_speed_mps},
      {"still_step_m", &q.still_step_m},
      {"light_horizon_s", &q.light_horizon_s},
      {"mode_bound_cap_m", &q.mode_bound_cap_m},
      {"mode_bound_scale_m", &q.mode_bound_scale_m}};
  for (const auto& [key, out] : constants) {
    if (!get_double(k, key, out, error)) {
      *error = path + ": " + *error;
      return false;
    }
  }
  if (z.agent_features != 5 + kNumAgentTypes + 3 || z.edge_features != kEdge ||
      z.lane_features != 4 + kNumMoves) {
    *error = path + ": feature counts " + std::to_string(z.agent_features) + "/" +
             std::to_string(z.edge_features) + "/" + std::to_string(z.lane_features) +
             " are not the 14/6/9 of model/PREPROCESSING.md";
    return false;
  }
  if (z.n_max < 1 || z.t_h < 1 || z.k < 3 || z.k_agents < 1 || z.k_agents > 64 || z.k_lanes < 1 ||
      z.k_lanes > 64 || z.k_lane_lane < 1 || z.k_lane_lane > 64 || z.l_max < 0 ||
      z.lanes_count < 1) {
    *error = path + ": a size is out of range (neighbour counts 1..64)";
    return false;
  }
  if ((z.lane_topology_slots != 0 && z.lane_topology_slots != kTopologySlots) ||
      z.lane_topology_slots > z.k_lane_lane) {
    *error = path + ": sizes.lane_topology_slots " + std::to_string(z.lane_topology_slots) +
             " is neither 0 nor 4 (predecessor, successor, left, right) within k_lane_lane " +
             std::to_string(z.k_lane_lane);
    return false;
  }
  *card = std::move(c);
  return true;
}

const MapLane* SceneMap::find(const std::string& id) const {
  const auto it = std::lower_bound(lanes.begin(), lanes.end(), id,
                                   [](const MapLane& l, const std::string& v) { return l.id < v; });
  return it != lanes.end() && it->id == id ? &*it : nullptr;
}

namespace {

// A [x, y] of two finite numbers.
bool read_point(const json& value, std::array<float, 2>* out) {
  if (!value.is_array() || value.size() < 2 || !value[0].is_number() || !value[1].is_number()) {
    return false;
  }
  const double x = value[0].get<double>(), y = value[1].get<double>();
  if (!std::isfinite(x) || !std::isfinite(y)) return false;
  *out = {static_cast<float>(x), static_cast<float>(y)};
  return true;
}

bool parse_map(const json& doc, const std::string& path, SceneMap* map, std::string* error) {
  if (!doc.is_object()) {
    *error = path + ": the map is not a JSON object (found " + std::string(doc.type_name()) + ")";
    return false;
  }
  // Two layouts: V2X-Seq's (a LANE object keyed by id, our INTERSECTION
  // object; recordings) and the exporter's golden one (a `lanes` list with
  // `lane_id` and numeric turn_direction, centre and diameter at the top).
  json lanes = json::object();
  json inter = doc.contains("INTERSECTION") ? doc["INTERSECTION"] : json::object();
  if (!inter.is_object()) {
    *error = path + ": INTERSECTION is not an object";
    return false;
  }
  if (doc.contains("LANE") && doc["LANE"].is_object()) {
    lanes = doc["LANE"];
  } else if (doc.contains("lanes") && doc["lanes"].is_array()) {
    for (const auto& l : doc["lanes"]) {
      if (!l.is_object() || !l.contains("lane_id") || !l["lane_id"].is_string()) {
        *error = path + ": a lane without a lane_id";
        return false;
      }
      lanes[l["lane_id"].get<std::string>()] = l;
    }
    if (doc.contains("center")) inter["center"] = doc["center"];
    if (doc.contains("diameter")) inter["diameter"] = doc["diameter"];
  } else {
    *error = path + ": no LANE object";
    return false;
  }
  SceneMap m;
  m.present = true;
  for (const auto& [id, entry] : lanes.items()) {
    const std::string where = path + ": lane " + id;
    MapLane lane;
    lane.id = id;
    if (!entry.is_object() || !entry.contains("centerline") ||
        !read_centerline(entry["centerline"], &lane.centerline)) {
      *error = where + ": centerline is not a finite list of at least 2 points";
      return false;
    }
    bool ok = true;
    const json turn = entry.value("turn_direction", json("NONE"));
    if (turn.is_number_integer()) {
      lane.turn_direction = turn.get<int>();  // out of range reads as unknown later
    } else {
      lane.turn_direction = move_of_name(turn.is_string() ? turn.get<std::string>() : "?", &ok);
    }
    if (!ok) {
      *error = where + ": unknown turn_direction " + turn.dump();
      return false;
    }
    // A named reference: clang 14 (the fuzz build) cannot capture a structured binding.
    const json& fields = entry;
    const auto flag = [&fields](const char* key) {
      return fields.contains(key) && fields[key].is_boolean() && fields[key].get<bool>();
    };
    lane.is_intersection = flag("is_intersection");
    lane.has_traffic_control = flag("has_traffic_control");
    if (entry.contains("predecessors") && entry["predecessors"].is_array()) {
      for (const auto& p : entry["predecessors"]) {
        if (p.is_string()) lane.predecessors.push_back(p.get<std::string>());
      }
    }
    if (entry.contains("successors") && entry["successors"].is_array()) {
      for (const auto& p : entry["successors"]) {
        if (p.is_string()) lane.successors.push_back(p.get<std::string>());
      }
    }
    // null (or not a string) = no neighbour.
    for (const auto& [key, out] : {std::pair{"l_neighbor_id", &lane.l_neighbor_id},
                                   std::pair{"r_neighbor_id", &lane.r_neighbor_id}}) {
      if (entry.contains(key) && entry[key].is_string()) *out = entry[key].get<std::string>();
    }
    if (entry.contains("signal_group") && entry["signal_group"].is_number_integer()) {
      lane.signal_group = entry["signal_group"].get<int>();
    }
    m.lanes.push_back(std::move(lane));
  }
  std::sort(m.lanes.begin(), m.lanes.end(),
            [](const MapLane& a, const MapLane& b) { return a.id < b.id; });
  // Without a centre or D (a V2X-Seq map), the intersection lanes' points.
  std::vector<std::array<double, 2>> inside;
  for (const MapLane& l : m.lanes) {
    if (l.is_intersection) inside.insert(inside.end(), l.centerline.begin(), l.centerline.end());
  }
  if (inter.contains("center")) {
    if (!read_point(inter["center"], &m.center)) {
      *error = path + ": center is not [x, y] of two finite numbers: " + inter["center"].dump();
      return false;
    }
  } else {
    const auto& pts = inside;
    double sx = 0, sy = 0;
    size_t n = 0;
    for (const MapLane& l : m.lanes) {
      if (!pts.empty() && !l.is_intersection) continue;
      for (const auto& p : l.centerline) {
        sx += p[0];
        sy += p[1];
        ++n;
      }
    }
    m.center = {static_cast<float>(sx / static_cast<double>(std::max<size_t>(n, 1))),
                static_cast<float>(sy / static_cast<double>(std::max<size_t>(n, 1)))};
  }
  if (inter.contains("diameter")) {
    // D sets the model's maneuver intervals: a wrong one moves predictions by metres.
    const json& d = inter["diameter"];
    if (!d.is_number() || !std::isfinite(d.get<double>()) || d.get<double>() <= 0.0 ||
        d.get<double>() > kMaxIntersectionDiameterM) {
      *error = path + ": diameter " + d.dump() + " is not a number of metres in (0, " +
               std::to_string(static_cast<int>(kMaxIntersectionDiameterM)) + "]";
      return false;
    }
    m.diameter = d.get<double>();
  } else {
    float best = 0.0f;
    for (const auto& p : inside) {
      const float dx = static_cast<float>(p[0]) - m.center[0];
      const float dy = static_cast<float>(p[1]) - m.center[1];
      best = std::max(best, std::sqrt(dx * dx + dy * dy));
    }
    m.diameter = 2.0 * static_cast<double>(best);
  }
  if (!std::isfinite(m.center[0]) || !std::isfinite(m.center[1]) || !std::isfinite(m.diameter)) {
    *error = path + ": non-finite intersection centre or diameter";
    return false;
  }
  *map = std::move(m);
  return true;
}

// Where each segment came from, for the lane topology: every piece of every
// lane in id order (the cut before the keep), and the kept row of each.
struct PieceIndex {
  std::vector<int> lane_first;    // per map lane: index of its first piece
  std::vector<int> lane_count;    // per map lane: its pieces before the keep
  std::vector<int> row_of_piece;  // per piece: kept row, -1 when cut
};

// A lane's kept rows, ascending (pieces of one lane are contiguous rows).
std::span<const int> kept_rows(const PieceIndex& x, size_t lane, std::vector<int>* scratch) {
  scratch->clear();
  const auto first = static_cast<size_t>(x.lane_first[lane]);
  for (size_t p = first; p < first + static_cast<size_t>(x.lane_count[lane]); ++p) {
    if (x.row_of_piece[p] >= 0) scratch->push_back(x.row_of_piece[p]);
  }
  return *scratch;
}

// preprocess.lane_topology for kept row `row`, piece `piece` of lane `lane`:
// the rows of its predecessor, successor, left and right neighbour, -1 when
// absent. Within a lane the previous and next kept piece; across lanes (only
// from a lane's first / last piece) the last / first kept piece of the first
// (byte-wise id) predecessor / successor lane that has one; a neighbour lane's
// kept piece nearest by float32 centre distance (ties: lower row). A relation
// to the row itself, to a cut piece or to an id the map lacks is absent.
std::array<int, kTopologySlots> topology_of(const SceneMap& map, const PieceIndex& x, size_t lane,
                                            int piece, int row,
                                            const std::vector<float>& seg_center) {
  std::vector<int> rows;
  const auto first_kept = [&](std::vector<std::string> ids, bool last) {
    std::sort(ids.begin(), ids.end());
    for (const std::string& id : ids) {
      const MapLane* other = map.find(id);
      if (other == nullptr) continue;
      const auto kept = kept_rows(x, static_cast<size_t>(other - map.lanes.data()), &rows);
      if (!kept.empty()) return last ? kept.back() : kept.front();
    }
    return -1;
  };
  const auto nearest = [&](const std::optional<std::string>& id) {
    const MapLane* other = id ? map.find(*id) : nullptr;
    if (other == nullptr) return -1;
    const auto ru = static_cast<size_t>(row);
    int best = -1;
    float best_d = 0.0f;
    for (int j : kept_rows(x, static_cast<size_t>(other - map.lanes.data()), &rows)) {
      const auto ju = static_cast<size_t>(j);
      const float dx = seg_center[ru * 2] - seg_center[ju * 2];
      const float dy = seg_center[ru * 2 + 1] - seg_center[ju * 2 + 1];
      const float d = std::sqrt(dx * dx + dy * dy);
      if (best < 0 || d < best_d) best = j, best_d = d;  // rows ascend: ties keep the lower
    }
    return best;
  };
  const MapLane& l = map.lanes[lane];
  const auto at = static_cast<size_t>(x.lane_first[lane] + piece);
  int pred = piece > 0 ? x.row_of_piece[at - 1] : first_kept(l.predecessors, true);
  int succ =
      piece + 1 < x.lane_count[lane] ? x.row_of_piece[at + 1] : first_kept(l.successors, false);
  std::array<int, kTopologySlots> out{pred, succ, nearest(l.l_neighbor_id),
                                      nearest(l.r_neighbor_id)};
  for (int& j : out) {
    if (j == row) j = -1;
  }
  return out;
}

// Relation ids (predecessors, successors, neighbours) that name no lane of
// the map: absent from the graph, counted.
int missing_relations(const SceneMap& map) {
  int missing = 0;
  for (const MapLane& l : map.lanes) {
    for (const auto* ids : {&l.predecessors, &l.successors}) {
      for (const std::string& id : *ids) missing += map.find(id) == nullptr ? 1 : 0;
    }
    for (const auto* id : {&l.l_neighbor_id, &l.r_neighbor_id}) {
      missing += id->has_value() && map.find(**id) == nullptr ? 1 : 0;
    }
  }
  return missing;
}

}  // namespace

bool load_map_json(const std::string& path, SceneMap* map, std::string* error) {
  std::ifstream in(path);
  if (!in) {
    *error = path + ": cannot open the map";
    return false;
  }
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    *error = path + ": not JSON: " + e.what();
    return false;
  }
  // The checks above name what is wrong; this catches any shape they missed,
  // so a malformed map is an error, never an abort.
  try {
    return parse_map(doc, path, map, error);
  } catch (const json::exception& e) {
    *error = path + ": malformed map: " + e.what();
    return false;
  }
}

SceneBuilder::SceneBuilder(const ModelCard& card) : card_(card), s_(card.sizes) {
  const auto n = static_cast<size_t>(s_.n_max);
  const auto t = static_cast<size_t>(s_.t_h);
  const auto m = static_cast<size_t>(s_.lanes_count);
  const auto l = static_cast<size_t>(s_.l_max);
  const auto kl = static_cast<size_t>(s_.k_lane_lane);
  const auto ka = static_cast<size_t>(s_.k_agents);
  const auto kn = static_cast<size_t>(s_.k_lanes);
  seg_center_.assign(m * 2, 0.0f);
  seg_heading_.assign(m, 0.0f);
  light_known_.assign(l, 0.0f);
  light_position_.assign(l * 2, 0.0f);
  light_heading_.assign(l, 0.0f);
  lane_attr_.assign(m * static_cast<size_t>(s_.lane_features), 0.0f);
  lane_nbr_index_.assign(m * kl, 0);
  lane_nbr_edge_.assign(m * kl * kEdge, 0.0f);
  lane_nbr_mask_.assign(m * kl, 0.0f);
  light_dir_.assign(l * kNumMoves, 0.0f);
  mode_bounds_.assign(static_cast<size_t>(s_.k) * 2, 0.0f);
  agent_feat_.assign(n * t * static_cast<size_t>(s_.agent_features), 0.0f);
  agent_mask_.assign(n * t, 0.0f);
  hist_edge_.assign(n * t * kEdge, 0.0f);
  agent_nbr_index_.assign(n * ka, 0);
  agent_nbr_edge_.assign(n * ka * kEdge, 0.0f);
  agent_nbr_mask_.assign(n * ka, 0.0f);
  lane_index_.assign(n * kn, 0);
  lane_edge_.assign(n * kn * kEdge, 0.0f);
  lane_edge_mask_.assign(n * kn, 0.0f);
  light_edge_.assign(n * l * kEdge, 0.0f);
  light_time_.assign(l * 3, 0.0f);
  light_mask_.assign(l, 0.0f);
  agent_pose_.assign(n * 4, 0.0f);
  // A table may hold more tracks than the model has rows (then the cut).
  candidates_.reserve(4096);
  row_slot_.assign(n, -1);
  history_.assign(n * t, TrackStep{});
  slot_color_.assign(l, {});
  slot_remaining_.assign(l, {});
}

bool SceneBuilder::build_map(const SceneMap& map, std::span<const SignalHead> heads,
                             std::string* error) {
  const SceneConstants& c = card_.constants;
  map_stats_ = MapStats{};
  const double cx = static_cast<double>(map.center[0]);
  const double cy = static_cast<double>(map.center[1]);
  center_ = map.present ? map.center : std::array<float, 2>{0.0f, 0.0f};

  // 1-3. Segments of every lane in id order, with their attributes.
  std::vector<std::string> controlled;
  for (const SignalHead& h : heads) controlled.push_back(h.lane_id);
  if (!valid_lane_geometry(map, c.segment_length_m, error)) return false;
  std::vector<Piece> pieces;
  std::vector<std::array<float, 9>> attrs;
  PieceIndex where;
  for (const MapLane& lane : map.lanes) {
    const size_t before = pieces.size();
    cut_polyline(lane.centerline, c.segment_length_m, &pieces);
    where.lane_first.push_back(static_cast<int>(before));
    where.lane_count.push_back(static_cast<int>(pieces.size() - before));
    const bool has_head =
        std::find(controlled.begin(), controlled.end(), lane.id) != controlled.end();
    for (size_t p = before; p < pieces.size(); ++p) {
      std::array<float, 9> a{};
      a[0] = static_cast<float>(pieces[p].length / c.segment_length_m);
      a[1] = lane.is_intersection ? 1.0f : 0.0f;
      a[2] = lane.has_traffic_control ? 1.0f : 0.0f;
      a[3] = has_head ? 1.0f : 0.0f;
      const int turn =
          lane.turn_direction >= 0 && lane.turn_direction < kNumMoves ? lane.turn_direction : 0;
      a[static_cast<size_t>(4 + turn)] = 1.0f;
      attrs.push_back(a);
    }
  }
  const int total = static_cast<int>(pieces.size());
  std::vector<int> keep(static_cast<size_t>(total));
  for (int i = 0; i < total; ++i) keep[static_cast<size_t>(i)] = i;
  if (total > s_.lanes_count) {
    std::vector<float> d(static_cast<size_t>(total));
    for (int i = 0; i < total; ++i) {
      const Piece& p = pieces[static_cast<size_t>(i)];
      const double mx = (p.sx + p.ex) / 2.0 - cx, my = (p.sy + p.ey) / 2.0 - cy;
      d[static_cast<size_t>(i)] = static_cast<float>(std::sqrt(mx * mx + my * my));
    }
    std::stable_sort(keep.begin(), keep.end(), [&d](int a, int b) {
      return d[static_cast<size_t>(a)] < d[static_cast<size_t>(b)];
    });
    keep.resize(static_cast<size_t>(s_.lanes_count));
    std::sort(keep.begin(), keep.end());
  }
  where.row_of_piece.assign(pieces.size(), -1);
  for (size_t r = 0; r < keep.size(); ++r) {
    where.row_of_piece[static_cast<size_t>(keep[r])] = static_cast<int>(r);
  }
  segment_count_ = static_cast<int>(keep.size());
  map_stats_.segments = segment_count_;
  map_stats_.segments_cut = total - segment_count_;
  std::fill(seg_center_.begin(), seg_center_.end(), 0.0f);
  std::fill(seg_heading_.begin(), seg_heading_.end(), 0.0f);
  std::fill(lane_attr_.begin(), lane_attr_.end(), 0.0f);
  for (int r = 0; r < segment_count_; ++r) {
    const Piece& p = pieces[static_cast<size_t>(keep[static_cast<size_t>(r)])];
    const auto ru = static_cast<size_t>(r);
    seg_center_[ru * 2] = static_cast<float>((p.sx + p.ex) / 2.0);
    seg_center_[ru * 2 + 1] = static_cast<float>((p.sy + p.ey) / 2.0);
    seg_heading_[ru] = static_cast<float>(std::atan2(p.ey - p.sy, p.ex - p.sx));
    std::copy_n(attrs[static_cast<size_t>(keep[ru])].begin(), s_.lane_features,
                lane_attr_.begin() + static_cast<std::ptrdiff_t>(ru * 9));
  }

  // 4. Lane graph: the topology slots first (when the card has them), then
  // the nearest segments within the lane radius.
  const Geo geo{static_cast<float>(c.dist_scale_m), static_cast<float>(c.dt_scale_s)};
  const float lane_radius = static_cast<float>(c.lane_radius_m);
  std::fill(lane_nbr_index_.begin(), lane_nbr_index_.end(), 0);
  std::fill(lane_nbr_edge_.begin(), lane_nbr_edge_.end(), 0.0f);
  std::fill(lane_nbr_mask_.begin(), lane_nbr_mask_.end(), 0.0f);
  const auto kl = static_cast<size_t>(s_.k_lane_lane);
  const int topo = s_.lane_topology_slots;
  const auto set_edge = [&](size_t a, size_t slot, size_t b) {
    const size_t e = a * kl + slot;
    lane_nbr_index_[e] = static_cast<int64_t>(b);
    lane_nbr_mask_[e] = 1.0f;
    polar_edge(seg_center_[a * 2], seg_center_[a * 2 + 1], seg_heading_[a], seg_center_[b * 2],
               seg_center_[b * 2 + 1], seg_heading_[b], 0.0f, geo, &lane_nbr_edge_[e * kEdge]);
  };
  if (topo > 0) {
    map_stats_.relations_missing = missing_relations(map);
    for (size_t lane = 0; lane < map.lanes.size(); ++lane) {
      for (int piece = 0; piece < where.lane_count[lane]; ++piece) {
        const int row = where.row_of_piece[static_cast<size_t>(where.lane_first[lane] + piece)];
        if (row < 0) continue;
        const auto rel = topology_of(map, where, lane, piece, row, seg_center_);
        for (size_t slot = 0; slot < rel.size(); ++slot) {
          if (rel[slot] >= 0)
            set_edge(static_cast<size_t>(row), slot, static_cast<size_t>(rel[slot]));
        }
      }
    }
  }
  TopK top;
  for (int a = 0; a < segment_count_; ++a) {
    top.reset(s_.k_lane_lane - topo);
    const float ax = seg_center_[static_cast<size_t>(a) * 2];
    const float ay = seg_center_[static_cast<size_t>(a) * 2 + 1];
    for (int b = 0; b < segment_count_; ++b) {
      if (b == a) continue;
      const float dx = ax - seg_center_[static_cast<size_t>(b) * 2];
      const float dy = ay - seg_center_[static_cast<size_t>(b) * 2 + 1];
      const float d = std::sqrt(dx * dx + dy * dy);
      if (d <= lane_radius) top.offer(d, b);
    }
    for (int j = 0; j < top.count; ++j) {
      set_edge(static_cast<size_t>(a), static_cast<size_t>(topo + j),
               static_cast<size_t>(top.i[static_cast<size_t>(j)]));
    }
  }

  // 5. Signal heads: the L_max nearest the centre, in scene order.
  const int n_heads = static_cast<int>(heads.size());
  map_stats_.heads = n_heads;
  std::vector<int> slots(static_cast<size_t>(n_heads));
  for (int i = 0; i < n_heads; ++i) slots[static_cast<size_t>(i)] = i;
  if (n_heads > s_.l_max) {
    std::vector<float> d(static_cast<size_t>(n_heads));
    for (int i = 0; i < n_heads; ++i) {
      const double dx = static_cast<double>(heads[static_cast<size_t>(i)].x) - cx;
      const double dy = static_cast<double>(heads[static_cast<size_t>(i)].y) - cy;
      // NaN (unknown) positions sort last, as numpy's lexsort puts them.
      const float v = static_cast<float>(std::sqrt(dx * dx + dy * dy));
      d[static_cast<size_t>(i)] = std::isnan(v) ? std::numeric_limits<float>::infinity() : v;
    }
    std::stable_sort(slots.begin(), slots.end(), [&d](int a, int b) {
      return d[static_cast<size_t>(a)] < d[static_cast<size_t>(b)];
    });
    slots.resize(static_cast<size_t>(s_.l_max));
    std::sort(slots.begin(), slots.end());
  }
  map_stats_.heads_cut = n_heads - static_cast<int>(slots.size());
  head_slot_.assign(static_cast<size_t>(n_heads), -1);
  std::fill(light_dir_.begin(), light_dir_.end(), 0.0f);
  std::fill(light_known_.begin(), light_known_.end(), 0.0f);
  std::fill(light_position_.begin(), light_position_.end(), 0.0f);
  std::fill(light_heading_.begin(), light_heading_.end(), 0.0f);
  for (size_t slot = 0; slot < slots.size(); ++slot) {
    const SignalHead& h = heads[static_cast<size_t>(slots[slot])];
    head_slot_[static_cast<size_t>(slots[slot])] = static_cast<int>(slot);
    const int move = h.direction >= 0 && h.direction < kNumMoves ? h.direction : 0;
    light_dir_[slot * kNumMoves + static_cast<size_t>(move)] = 1.0f;
    if (!std::isfinite(h.x) || !std::isfinite(h.y)) {
      ++map_stats_.heads_unknown_position;
      continue;
    }
    light_known_[slot] = 1.0f;
    light_position_[slot * 2] = h.x;
    light_position_[slot * 2 + 1] = h.y;
    const auto hx = static_cast<double>(h.x), hy = static_cast<double>(h.y);
    const MapLane* lane = map.present ? map.find(h.lane_id) : nullptr;
    if (lane) {
      light_heading_[slot] = static_cast<float>(heading_near(lane->centerline, hx, hy));
    } else {
      ++map_stats_.heads_unknown_lane;
      light_heading_[slot] = static_cast<float>(std::atan2(cy - hy, cx - hx));
    }
  }

  // 6. Maneuver intervals from D.
  const int k = s_.k;
  const double d = std::max(map.present ? map.diameter : 30.0, 1.5 * (k - 2));
  std::vector<double> edges = {0.0, 1.0};
  for (int i = 1; i < k - 2; ++i) edges.push_back(d * i / (k - 2));
  edges.push_back(d);
  edges.push_back(std::numeric_limits<double>::infinity());
  const auto scale = static_cast<float>(c.mode_bound_scale_m);
  for (int i = 0; i < k; ++i) {
    const double lo = edges[static_cast<size_t>(i)];
    const double hi = std::min(edges[static_cast<size_t>(i) + 1], c.mode_bound_cap_m);
    mode_bounds_[static_cast<size_t>(i) * 2] = static_cast<float>(lo) / scale;
    mode_bounds_[static_cast<size_t>(i) * 2 + 1] = static_cast<float>(hi) / scale;
  }
  (void)error;
  return true;
}

FrameStats SceneBuilder::build_frame(const TrackTable& tracks, std::span<const HeadLight> lights,
                                     int row_limit) {
  const SceneConstants& c = card_.constants;
  FrameStats stats;
  const int limit = std::clamp(row_limit, 0, s_.n_max);
  const auto T = static_cast<size_t>(s_.t_h);
  const auto F = static_cast<size_t>(s_.agent_features);
  const auto L = static_cast<size_t>(s_.l_max);
  const auto KA = static_cast<size_t>(s_.k_agents);
  const auto KN = static_cast<size_t>(s_.k_lanes);
  const Geo geo{static_cast<float>(c.dist_scale_m), static_cast<float>(c.dt_scale_s)};

  // 1. Present agents: observed in the newest step.
  candidates_.clear();
  const float ccx = center_[0], ccy = center_[1];
  for (const int slot : tracks.live_slots()) {
    if (tracks.missing_steps(slot) != 0) continue;
    const TrackStep* now = tracks.newest(slot);
    if (!now || !now->motion.valid) continue;
    if (candidates_.size() == candidates_.capacity()) break;  // never grow in the cycle
    const float dx = now->motion.position.x - ccx;
    const float dy = now->motion.position.y - ccy;
    candidates_.push_back({std::sqrt(dx * dx + dy * dy), tracks.track_id(slot), slot});
  }
  int n = static_cast<int>(candidates_.size());
  if (n > limit) {
    std::sort(candidates_.begin(), candidates_.end(), [](const Candidate& a, const Candidate& b) {
      return a.distance < b.distance || (a.distance == b.distance && a.track_id < b.track_id);
    });
    stats.cut = n - limit;
    n = limit;
  }
  std::sort(candidates_.begin(), candidates_.begin() + n,
            [](const Candidate& a, const Candidate& b) { return a.track_id < b.track_id; });
  const auto nu = static_cast<size_t>(n);

  // Rows in use now or in the last frame are cleared; the rest stay zero.
  const auto clear = static_cast<size_t>(std::max(n, dirty_rows_));
  const auto zero = [clear](auto& v, size_t per_row) {
    std::fill_n(v.begin(), clear * per_row, 0);
  };
  zero(agent_feat_, T * F);
  zero(agent_mask_, T);
  zero(hist_edge_, T * kEdge);
  zero(agent_nbr_index_, KA);
  zero(agent_nbr_edge_, KA * kEdge);
  zero(agent_nbr_mask_, KA);
  zero(lane_index_, KN);
  zero(lane_edge_, KN * kEdge);
  zero(lane_edge_mask_, KN);
  zero(light_edge_, L * kEdge);
  zero(agent_pose_, 4);
  dirty_rows_ = n;
  rows_ = n;

  // 2-4. History features and edges to the history.
  const auto still_speed = static_cast<float>(c.still_speed_mps);
  const auto still_step = static_cast<float>(c.still_step_m);
  const auto speed_scale = static_cast<float>(c.speed_scale_mps);
  const auto length_scale = static_cast<float>(c.length_scale_m);
  const auto width_scale = static_cast<float>(c.width_scale_m);
  const auto step_scale = static_cast<float>(c.step_scale_m);
  const auto dt_s = static_cast<float>(c.dt_s);
  for (size_t r = 0; r < nu; ++r) {
    const int slot = candidates_[r].slot;
    row_slot_[r] = slot;
    const std::span<TrackStep> h(&history_[r * T], T);
    tracks.history(slot, h);
    const int type = std::clamp(static_cast<int>(tracks.type(slot)) - 1, 0, kNumAgentTypes - 1);
    const TrackStep& now = h[T - 1];
    const float px = now.motion.position.x, py = now.motion.position.y, ph = now.heading;
    for (size_t t = 0; t < T; ++t) {
      const TrackStep& st = h[t];
      if (!st.motion.valid) continue;
      float* f = &agent_feat_[(r * T + t) * F];
      const float vx = st.motion.velocity.x, vy = st.motion.velocity.y;
      const float speed = std::sqrt(vx * vx + vy * vy);
      const float ch = std::cos(st.heading), sh = std::sin(st.heading);
      const bool moving = speed > still_speed;
      f[0] = speed / speed_scale;
      f[1] = moving ? (ch * vx + sh * vy) / speed : 1.0f;
      f[2] = moving ? (ch * vy - sh * vx) / speed : 0.0f;
      f[3] = st.length / length_scale;
      f[4] = st.width / width_scale;
      f[5 + type] = 1.0f;
      float ddx = 0.0f, ddy = 0.0f;
      if (t > 0 && h[t - 1].motion.valid) {
        ddx = st.motion.position.x - h[t - 1].motion.position.x;
        ddy = st.motion.position.y - h[t - 1].motion.position.y;
      }
      const float step = std::sqrt(ddx * ddx + ddy * ddy);
      const bool stepped = step > still_step;
      f[11] = step / step_scale;
      f[12] = stepped ? (ch * ddx + sh * ddy) / step : 1.0f;
      f[13] = stepped ? (ch * ddy - sh * ddx) / step : 0.0f;
      agent_mask_[r * T + t] = 1.0f;
      const float dt = (static_cast<float>(t) - static_cast<float>(T - 1)) * dt_s;
      polar_edge(px, py, ph, st.motion.position.x, st.motion.position.y, st.heading, dt, geo,
                 &hist_edge_[(r * T + t) * kEdge]);
    }
    float* pose = &agent_pose_[r * 4];
    pose[0] = px;
    pose[1] = py;
    pose[2] = std::cos(ph);
    pose[3] = std::sin(ph);
  }

  // 5. Agent neighbours within the radius.
  const auto radius = static_cast<float>(c.radius_m);
  const auto lane_radius = static_cast<float>(c.lane_radius_m);
  TopK top;
  for (size_t r = 0; r < nu; ++r) {
    const float* p = &agent_pose_[r * 4];
    const float ph = history_[r * T + T - 1].heading;
    top.reset(s_.k_agents);
    for (size_t o = 0; o < nu; ++o) {
      if (o == r) continue;
      const float dx = p[0] - agent_pose_[o * 4];
      const float dy = p[1] - agent_pose_[o * 4 + 1];
      const float d = std::sqrt(dx * dx + dy * dy);
      if (d <= radius) top.offer(d, static_cast<int>(o));
    }
    for (int j = 0; j < top.count; ++j) {
      const auto o = static_cast<size_t>(top.i[static_cast<size_t>(j)]);
      const size_t e = r * KA + static_cast<size_t>(j);
      agent_nbr_index_[e] = static_cast<int64_t>(o);
      agent_nbr_mask_[e] = 1.0f;
      polar_edge(p[0], p[1], ph, agent_pose_[o * 4], agent_pose_[o * 4 + 1],
                 history_[o * T + T - 1].heading, 0.0f, geo, &agent_nbr_edge_[e * kEdge]);
    }
    // 6. Lane segments within the lane radius.
    top.reset(s_.k_lanes);
    for (int m = 0; m < segment_count_; ++m) {
      const float dx = p[0] - seg_center_[static_cast<size_t>(m) * 2];
      const float dy = p[1] - seg_center_[static_cast<size_t>(m) * 2 + 1];
      const float d = std::sqrt(dx * dx + dy * dy);
      if (d <= lane_radius) top.offer(d, m);
    }
    for (int j = 0; j < top.count; ++j) {
      const auto m = static_cast<size_t>(top.i[static_cast<size_t>(j)]);
      const size_t e = r * KN + static_cast<size_t>(j);
      lane_index_[e] = static_cast<int64_t>(m);
      lane_edge_mask_[e] = 1.0f;
      polar_edge(p[0], p[1], ph, seg_center_[m * 2], seg_center_[m * 2 + 1], seg_heading_[m], 0.0f,
                 geo, &lane_edge_[e * kEdge]);
    }
  }

  // 8. Light times per slot.
  for (size_t l = 0; l < L; ++l) {
    slot_color_[l] = {};
    slot_remaining_[l] = {};
  }
  for (size_t head = 0; head < head_slot_.size() && head < lights.size(); ++head) {
    const int slot = head_slot_[head];
    if (slot < 0) continue;
    slot_color_[static_cast<size_t>(slot)] = lights[head].color;
    slot_remaining_[static_cast<size_t>(slot)] = lights[head].remaining;
  }
  const auto horizon = static_cast<float>(c.light_horizon_s);
  // Features red, green, yellow; colour codes 1 red, 2 yellow, 3 green.
  constexpr std::array<uint8_t, 3> kFeatureColour = {1, 3, 2};
  for (size_t l = 0; l < L; ++l) {
    float* out = &light_time_[l * 3];
    out[0] = out[1] = out[2] = 0.0f;
    light_mask_[l] = 0.0f;
    const auto& col = slot_color_[l];
    if (col[0] == 0 || light_known_[l] == 0.0f) continue;
    std::array<float, 3> rem{};
    for (size_t i = 0; i < 3; ++i) {
      const float v = slot_remaining_[l][i];
      // np.clip keeps NaN; a NaN time is treated as unknown below.
      rem[i] = std::isnan(v) ? v : std::min(std::max(v, 0.0f), horizon);
    }
    if (std::isnan(rem[0])) continue;
    light_mask_[l] = 1.0f;
    ++stats.lights_on;
    for (size_t j = 0; j < 3; ++j) {
      const uint8_t colour = kFeatureColour[j];
      if (col[0] == colour) {
        out[j] = -rem[0];
        continue;
      }
      float t = rem[0];
      float value = horizon;
      for (size_t nxt = 1; nxt < 3; ++nxt) {
        if (col[nxt] == colour) {
          value = t;
          break;
        }
        t = t + rem[nxt];
      }
      out[j] = std::min(value, horizon);
    }
  }

  // 7. Edges to every head slot that is on.
  for (size_t r = 0; r < nu; ++r) {
    const float* p = &agent_pose_[r * 4];
    const float ph = history_[r * T + T - 1].heading;
    for (size_t l = 0; l < L; ++l) {
      if (light_mask_[l] == 0.0f) continue;
      polar_edge(p[0], p[1], ph, light_position_[l * 2], light_position_[l * 2 + 1],
                 light_heading_[l], 0.0f, geo, &light_edge_[(r * L + l) * kEdge]);
    }
  }
  stats.agents = n;
  return stats;
}

std::vector<SceneBuilder::TensorView> SceneBuilder::tensors() const {
  const int n = s_.n_max, t = s_.t_h, m = s_.lanes_count, l = s_.l_max;
  return {
      {"lane_attr", false, lane_attr_.data(), lane_attr_.size(), {m, s_.lane_features}},
      {"lane_nbr_index", true, lane_nbr_index_.data(), lane_nbr_index_.size(), {m, s_.k_lane_lane}},
      {"lane_nbr_edge",
       false,
       lane_nbr_edge_.data(),
       lane_nbr_edge_.size(),
       {m, s_.k_lane_lane, kEdge}},
      {"lane_nbr_mask", false, lane_nbr_mask_.data(), lane_nbr_mask_.size(), {m, s_.k_lane_lane}},
      {"light_dir", false, light_dir_.data(), light_dir_.size(), {l, kNumMoves}},
      {"mode_bounds", false, mode_bounds_.data(), mode_bounds_.size(), {s_.k, 2}},
      {"agent_feat", false, agent_feat_.data(), agent_feat_.size(), {n, t, s_.agent_features}},
      {"agent_mask", false, agent_mask_.data(), agent_mask_.size(), {n, t}},
      {"hist_edge", false, hist_edge_.data(), hist_edge_.size(), {n, t, kEdge}},
      {"agent_nbr_index", true, agent_nbr_index_.data(), agent_nbr_index_.size(), {n, s_.k_agents}},
      {"agent_nbr_edge",
       false,
       agent_nbr_edge_.data(),
       agent_nbr_edge_.size(),
       {n, s_.k_agents, kEdge}},
      {"agent_nbr_mask", false, agent_nbr_mask_.data(), agent_nbr_mask_.size(), {n, s_.k_agents}},
      {"lane_index", true, lane_index_.data(), lane_index_.size(), {n, s_.k_lanes}},
      {"lane_edge", false, lane_edge_.data(), lane_edge_.size(), {n, s_.k_lanes, kEdge}},
      {"lane_edge_mask", false, lane_edge_mask_.data(), lane_edge_mask_.size(), {n, s_.k_lanes}},
      {"light_edge", false, light_edge_.data(), light_edge_.size(), {n, l, kEdge}},
      {"light_time", false, light_time_.data(), light_time_.size(), {l, 3}},
      {"light_mask", false, light_mask_.data(), light_mask_.size(), {l}},
      {"agent_pose", false, agent_pose_.data(), agent_pose_.size(), {n, 4}},
  };
}

}  // namespace i2x::runtime
