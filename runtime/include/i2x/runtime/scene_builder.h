// The model's input tensors from the runtime's state, exactly as
// model/i2xtraj/preprocess.py builds them (model/PREPROCESSING.md; DESIGN
// contract 3, checked against the exporter's golden scenes to 1e-5).
//
// Two stages, as the graph has them:
// - the map stage, once at start-up (build_map): lane segments, the lane
//   graph (with the card's lane_topology_slots = 4 its first slots are each
//   segment's predecessor, successor, left and right neighbour from the map's
//   relations, the rest the nearest segments), the signal heads' slots, stop lines and headings,
//   mode_bounds. It reads the map JSON and may allocate;
// - the frame stage, every cycle (build_frame): agents present now from the
//   TrackTable (rows sorted by track id; beyond the row limit the nearest to
//   the map centre stay, ties by the lower track id, the rest are counted as
//   cut), their history (drop-outs masked, never filled in), neighbours, lane
//   and light edges, light times from one HeadLight per signal head. It writes
//   only into buffers sized at construction: no allocation.
//
// Every size and constant comes from the model card (load_model_card), never
// from a second hand-typed copy. The per-agent tensors are stored for the
// card's N_max rows, row-major with the agent first, and zero beyond the rows
// in use: the first N rows of each are exactly the tensor of a model variant
// generated for N_max = N, so one builder feeds every variant.
//
// Float rules (what makes parity exact): per-cycle values in float32 with
// sqrt(dx*dx + dy*dy) (never hypot), cos/sin of float32 arguments, no atan2;
// the map stage in float64 where preprocess.py is. This file's .cc builds with
// -ffp-contract=off so no multiply-add is fused.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "i2x/runtime/track_table.h"

namespace i2x::runtime {

// The card's `sizes`.
struct SceneSizes {
  int n_max = 0, t_h = 0, t_f = 0, k = 0, k_agents = 0, k_lanes = 0, l_max = 0;
  int lanes_count = 0, k_lane_lane = 0;
  // The first lane-graph slots that carry the map's topology (predecessor,
  // successor, left, right: 4), or 0 (nearest segments only; models before
  // issue 16, whose cards have no `lane_topology_slots`).
  int lane_topology_slots = 0;
  int agent_features = 0, edge_features = 0, lane_features = 0;
};

// The card's `constants`, as the float64 values preprocess.py starts from.
struct SceneConstants {
  double dt_s = 0, radius_m = 0, lane_radius_m = 0, segment_length_m = 0, dist_scale_m = 0;
  double dt_scale_s = 0, speed_scale_mps = 0, length_scale_m = 0, width_scale_m = 0;
  double step_scale_m = 0, still_speed_mps = 0, still_step_m = 0, light_horizon_s = 0;
  double mode_bound_cap_m = 0, mode_bound_scale_m = 0;
};

struct ModelCard {
  std::string name;
  SceneSizes sizes;
  SceneConstants constants;
};

// Reads models/<name>/model_card.json. False with `error` naming the key when
// a size or constant is missing, or when the feature counts are not the ones
// this builder writes (14 agent, 6 edge, 9 lane features).
bool load_model_card(const std::string& path, ModelCard* card, std::string* error);

// One lane of the map JSON (V2X-Seq `LANE` entry). Points are the float32
// values the JSON's numbers round to, widened to float64 as preprocess.py
// reads them.
struct MapLane {
  std::string id;
  std::vector<std::array<double, 2>> centerline;
  int turn_direction = 0;  // MOVE_*: unknown, straight, left, right, U-turn
  bool is_intersection = false;
  bool has_traffic_control = false;
  std::vector<std::string> predecessors;
  std::vector<std::string> successors;
  // Neighbour lane ids; empty optional = none. A relation naming a lane the
  // map does not have is simply absent from the lane graph (counted in
  // MapStats::relations_missing).
  std::optional<std::string> l_neighbor_id, r_neighbor_id;
  int signal_group = 0;  // controlling group of an intersection connector; 0 = none
};

// A map's intersection diameter above this is refused: no signalised
// intersection spans 500 m, and D sets the model's maneuver intervals.
inline constexpr double kMaxIntersectionDiameterM = 500.0;

struct SceneMap {
  bool present = false;        // false: no lanes, centre (0, 0), D = 30 m
  std::vector<MapLane> lanes;  // sorted by id (byte-wise)
  std::array<float, 2> center{};
  double diameter = 30.0;
  const MapLane* find(const std::string& id) const;
};

// Reads a map JSON (sim/i2xsim/mapjson.py layout). False with the file and
// lane in `error` when malformed.
bool load_map_json(const std::string& path, SceneMap* map, std::string* error);

// One signal head (one stop line and movement), in scene order.
struct SignalHead {
  float x = 0.0f, y = 0.0f;  // stop line; NaN when unknown (the slot stays masked)
  int direction = 0;         // MOVE_* (pedestrian/bicycle read as unknown in light_dir)
  std::string lane_id;       // the incoming lane it controls
  int signal_group = 0;      // the controller's group that drives it; 0 = unknown
};

// A head's colours now: the current one and the next two (io::SignalColor
// numbering: 0 unknown, 1 red, 2 yellow, 3 green) and how long each lasts,
// the first one's time remaining, seconds.
struct HeadLight {
  std::array<uint8_t, 3> color{};
  std::array<float, 3> remaining{};
};

struct FrameStats {
  int agents = 0;     // rows written
  int cut = 0;        // present agents beyond the row limit
  int lights_on = 0;  // head slots with light_mask 1
};

struct MapStats {
  int segments = 0;
  int segments_cut = 0;
  int heads = 0;
  int heads_cut = 0;
  int heads_unknown_position = 0;
  int heads_unknown_lane = 0;  // heading points at the centre instead
  // Predecessor/successor/neighbour ids naming no lane of the map (untrusted
  // input: the relation is absent, as preprocess.py has it); counted only
  // when the card has lane topology slots.
  int relations_missing = 0;
};

class SceneBuilder {
 public:
  explicit SceneBuilder(const ModelCard& card);

  // The map stage; false with `error` when the card's sizes cannot hold it.
  bool build_map(const SceneMap& map, std::span<const SignalHead> heads, std::string* error);
  const MapStats& map_stats() const { return map_stats_; }
  // Scene head index -> light slot, -1 when cut.
  std::span<const int> head_slots() const { return head_slot_; }

  // The frame stage at the table's newest step, with at most `row_limit`
  // (<= N_max) rows. `lights` holds one entry per scene head.
  FrameStats build_frame(const TrackTable& tracks, std::span<const HeadLight> lights,
                         int row_limit);
  // Table slot of each row of the last frame.
  std::span<const int> row_slots() const { return {row_slot_.data(), static_cast<size_t>(rows_)}; }
  int rows() const { return rows_; }

  const ModelCard& card() const { return card_; }

  // Static inputs.
  const float* lane_attr() const { return lane_attr_.data(); }
  const int64_t* lane_nbr_index() const { return lane_nbr_index_.data(); }
  const float* lane_nbr_edge() const { return lane_nbr_edge_.data(); }
  const float* lane_nbr_mask() const { return lane_nbr_mask_.data(); }
  const float* light_dir() const { return light_dir_.data(); }
  const float* mode_bounds() const { return mode_bounds_.data(); }
  // Frame inputs (N_max rows each where per agent).
  const float* agent_feat() const { return agent_feat_.data(); }
  const float* agent_mask() const { return agent_mask_.data(); }
  const float* hist_edge() const { return hist_edge_.data(); }
  const int64_t* agent_nbr_index() const { return agent_nbr_index_.data(); }
  const float* agent_nbr_edge() const { return agent_nbr_edge_.data(); }
  const float* agent_nbr_mask() const { return agent_nbr_mask_.data(); }
  const int64_t* lane_index() const { return lane_index_.data(); }
  const float* lane_edge() const { return lane_edge_.data(); }
  const float* lane_edge_mask() const { return lane_edge_mask_.data(); }
  const float* light_edge() const { return light_edge_.data(); }
  const float* light_time() const { return light_time_.data(); }
  const float* light_mask() const { return light_mask_.data(); }
  const float* agent_pose() const { return agent_pose_.data(); }

  // Every input by the card's name, with its element count for N_max rows
  // (tests and the --dump-inputs debug option).
  struct TensorView {
    const char* name;
    bool is_int64;
    const void* data;
    size_t elements;
    std::vector<int> shape;
  };
  std::vector<TensorView> tensors() const;

 private:
  struct Candidate {
    float distance;
    uint32_t track_id;
    int slot;
  };

  ModelCard card_;
  SceneSizes s_;
  MapStats map_stats_;
  int segment_count_ = 0;
  std::vector<float> seg_center_;   // [lanes_count, 2]
  std::vector<float> seg_heading_;  // [lanes_count]
  std::vector<int> head_slot_;
  std::vector<float> light_known_, light_position_, light_heading_;  // per slot
  std::array<float, 2> center_{};

  std::vector<float> lane_attr_, lane_nbr_edge_, lane_nbr_mask_, light_dir_, mode_bounds_;
  std::vector<int64_t> lane_nbr_index_;

  std::vector<float> agent_feat_, agent_mask_, hist_edge_, agent_nbr_edge_, agent_nbr_mask_;
  std::vector<float> lane_edge_, lane_edge_mask_, light_edge_, light_time_, light_mask_;
  std::vector<float> agent_pose_;
  std::vector<int64_t> agent_nbr_index_, lane_index_;

  std::vector<Candidate> candidates_;
  std::vector<int> row_slot_;
  std::vector<TrackStep> history_;  // [N_max, T_h]
  std::vector<std::array<uint8_t, 3>> slot_color_;
  std::vector<std::array<float, 3>> slot_remaining_;
  int rows_ = 0;
  int dirty_rows_ = 0;
};

}  // namespace i2x::runtime
