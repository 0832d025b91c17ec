// The RSU's view of every agent: a fixed-capacity table of tracks, each with a
// ring buffer of the last T_h steps. Storage is sized once at construction;
// step(), observe() and history() never allocate.
//
// Time advances in whole steps (10 Hz): begin_step() opens a step in which
// every track is unobserved, observe() fills the step for one agent, and
// end_step() ages and evicts. A track not observed in a step keeps an invalid
// (masked) history entry there: drop-outs are never filled in.
//
// More agents than capacity: the table keeps the most relevant. A track not
// observed in the open step is the first to make room (the most stale, then
// the farthest from the intersection centre); if every track was observed in
// this step, a new agent nearer the centre than the farthest tracked one
// replaces it. Either way counts as evicted_for_capacity; a new agent that
// does not qualify is refused (rejected_capacity). Distances are those of the
// newest observed positions.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "i2x/runtime/cv_predictor.h"
#include "i2x/tracks/track_frame.h"

namespace i2x::runtime {

using payload::AgentType;
// One agent as a track source (CSV replay, UDP feed) reports it in one frame.
using AgentObservation = tracks::Track;

struct TrackTableConfig {
  int capacity = 256;          // N_max of the board profile
  int history_steps = 50;      // T_h of the model card
  int max_missing_steps = 10;  // evicted after this many unobserved steps in a row
  Vec2 center;                 // intersection centre: relevance when full
};

struct TrackTableCounters {
  uint64_t accepted = 0;
  uint64_t created = 0;
  uint64_t evicted_missing = 0;
  uint64_t evicted_for_capacity = 0;
  uint64_t rejected_capacity = 0;
  uint64_t rejected_duplicate = 0;   // the same id twice in one step
  uint64_t rejected_non_finite = 0;  // NaN or inf in a field
};

// The full per-step state of one agent inside the table.
struct TrackStep {
  HistoryStep motion;  // position, velocity, valid
  float heading = 0.0f;
  // As observed at this step: the model reads sizes per history step.
  float length = 0.0f;
  float width = 0.0f;
};

class TrackTable {
 public:
  explicit TrackTable(const TrackTableConfig& config);

  // Opens the next step: every live track starts it unobserved.
  void begin_step();
  // Records one observation in the open step. Returns false if it was refused
  // (see the counters for why).
  bool observe(const AgentObservation& obs);
  // Closes the step: tracks unobserved for more than max_missing_steps go.
  void end_step();

  int capacity() const { return config_.capacity; }
  int history_steps() const { return config_.history_steps; }
  int size() const { return live_count_; }
  // Live slots in ascending slot order; stable for a track while it lives.
  std::span<const int> live_slots() const { return {live_list_.data(), live_list_.size()}; }

  uint32_t track_id(int slot) const { return slots_[static_cast<size_t>(slot)].track_id; }
  AgentType type(int slot) const { return slots_[static_cast<size_t>(slot)].type; }
  float length(int slot) const { return slots_[static_cast<size_t>(slot)].length; }
  float width(int slot) const { return slots_[static_cast<size_t>(slot)].width; }
  int missing_steps(int slot) const { return slots_[static_cast<size_t>(slot)].missing_steps; }
  // Copies the slot's history into out[0..history_steps), oldest first, the
  // open (or last closed) step last. Steps before the track existed are invalid.
  void history(int slot, std::span<TrackStep> out) const;
  // The newest valid step, or nullptr if the track has none in its window.
  const TrackStep* newest(int slot) const;

  // Slot of a live track id, or -1.
  int find(uint32_t track_id) const;

  const TrackTableCounters& counters() const { return counters_; }
  uint64_t steps() const { return step_; }

 private:
  struct Slot {
    uint32_t track_id = 0;
    AgentType type = AgentType::kUnknown;
    float length = 0.0f;
    float width = 0.0f;
    bool live = false;
    bool observed_this_step = false;
    int missing_steps = 0;
    float distance2 = 0.0f;  // to the centre, from the newest observation
  };

  int ring_index(uint64_t step) const {
    return static_cast<int>(step % static_cast<uint64_t>(config_.history_steps));
  }
  TrackStep& cell(int slot, int ring) {
    return ring_[static_cast<size_t>(slot) * static_cast<size_t>(config_.history_steps) +
                 static_cast<size_t>(ring)];
  }
  const TrackStep& cell(int slot, int ring) const {
    return ring_[static_cast<size_t>(slot) * static_cast<size_t>(config_.history_steps) +
                 static_cast<size_t>(ring)];
  }
  int allocate_slot(const AgentObservation& obs, float distance2);
  int capacity_victim(float new_distance2) const;
  void release_slot(int slot);
  void index_insert(uint32_t track_id, int slot);
  void index_erase(uint32_t track_id);
  void rebuild_live_list();

  TrackTableConfig config_;
  std::vector<Slot> slots_;
  std::vector<TrackStep> ring_;  // [capacity][history_steps]
  std::vector<int> free_slots_;
  std::vector<int> live_list_;
  bool live_list_dirty_ = false;
  // Open-addressing id -> slot index, power-of-two size >= 2 * capacity;
  // keys are widened so that one value (kEmptyKey) can mean "free".
  std::vector<int64_t> index_keys_;
  std::vector<int> index_slots_;
  int live_count_ = 0;
  uint64_t step_ = 0;
  bool step_open_ = false;
  TrackTableCounters counters_;
};

}  // namespace i2x::runtime
