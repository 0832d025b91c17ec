// Which signal head is which light slot of the model, and its colours each
// cycle from the controller's SignalSnapshot.
//
// How the runtime knows each head (read once at start-up):
// - Stop line, movement and controlled lane come from the intersection's
//   V2X-Seq traffic-light CSV (columns x, y, direction, lane_id; only the
//   static columns and the first timestamp are read). Heads are keyed by
//   (lane_id, direction) in order of first appearance, exactly as
//   sim/i2xsim/v2xseq.load_lights orders them, which is the scene order the
//   model's light slots were trained with. The CAN, serial and TSCBM frames
//   carry signal groups, not stop lines, and the model card holds no geometry,
//   so this file is the one place the positions come from. In replay it is the
//   recording's traffic_lights.csv; live, the same file of the site.
// - The signal group that drives a head comes from the map JSON: the
//   intersection connector whose predecessor is the head's lane and whose
//   turn_direction is the head's movement carries `signal_group`. A head
//   without one (a pedestrian head, a map without groups) has group 0 and is
//   masked every cycle (light_mask 0), never guessed.
//
// Colours each cycle: the group's colour now is c0 and its likely end r0.
// The controller sends no later colours, so c1 and c2 follow the fixed
// sequence red -> green -> yellow -> red, and r1 is the group's duration of
// c1: learned from the snapshots (a colour's likely end on the first cycle it
// is seen) or, until then, the nominal durations in the CSV's first rows
// (remain_2, remain_3). An r1 still unknown reads as light_horizon_s, so the
// colour after next is "beyond the horizon" (counted, see counters()). A
// stale controller, an unknown colour or time, or group 0: the head is
// unknown and the model masks it.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "i2x/io/signal_snapshot.h"
#include "i2x/runtime/scene_builder.h"

namespace i2x::runtime {

struct SignalHeadTable {
  std::vector<SignalHead> heads;
  // Nominal duration (s) of each colour (index = io::SignalColor) per head, -1 unknown.
  std::vector<std::array<float, 4>> nominal_s;
};

// Reads the heads from a V2X-Seq traffic-light CSV and assigns their groups
// from `map`. False with the file and line in `error` when malformed.
bool load_signal_heads_csv(const std::string& path, const SceneMap& map, SignalHeadTable* table,
                           std::string* error);

struct SignalHeadCounters {
  uint64_t heads_unknown = 0;          // head-cycles masked: stale, unknown colour or group 0
  uint64_t next_duration_unknown = 0;  // head-cycles whose r1 read as the horizon
  uint64_t durations_learned = 0;
};

// Turns snapshots into one HeadLight per head; sized at construction,
// update() allocates nothing.
class SignalHeadStates {
 public:
  SignalHeadStates(const SignalHeadTable& table, float light_horizon_s);
  void update(const io::SignalSnapshot& snapshot);
  std::span<const HeadLight> lights() const { return lights_; }
  const SignalHeadCounters& counters() const { return counters_; }

 private:
  std::vector<int> group_;  // per head
  std::vector<HeadLight> lights_;
  // Per group (index group_id - 1): the colour last seen and the learned
  // duration of each colour.
  std::array<uint8_t, io::kMaxSignalGroups> last_color_{};
  std::array<std::array<float, 4>, io::kMaxSignalGroups> learned_s_{};
  std::vector<std::array<float, 4>> nominal_s_;
  float horizon_s_;
  SignalHeadCounters counters_;
};

}  // namespace i2x::runtime
