#include "i2x/runtime/track_table.h"

#include <cmath>
#include <limits>

namespace i2x::runtime {
namespace {

constexpr int64_t kEmptyKey = std::numeric_limits<int64_t>::min();

// splitmix64 finaliser: track ids are often sequential, so spread them.
uint64_t mix(uint32_t id) {
  uint64_t z = static_cast<uint64_t>(id) + 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

}  // namespace

TrackTable::TrackTable(const TrackTableConfig& config) : config_(config) {
  if (config_.capacity < 1) config_.capacity = 1;
  if (config_.history_steps < 1) config_.history_steps = 1;
  const auto capacity = static_cast<size_t>(config_.capacity);
  slots_.resize(capacity);
  ring_.resize(capacity * static_cast<size_t>(config_.history_steps));
  free_slots_.reserve(capacity);
  for (int s = config_.capacity - 1; s >= 0; --s) free_slots_.push_back(s);
  live_list_.reserve(capacity);
  size_t index_size = 1;
  while (index_size < 2 * capacity) index_size <<= 1;
  index_keys_.assign(index_size, kEmptyKey);
  index_slots_.assign(index_size, -1);
}

void TrackTable::begin_step() {
  if (step_open_) end_step();
  ++step_;
  step_open_ = true;
  const int r = ring_index(step_);
  for (const int slot : live_list_) {
    cell(slot, r) = TrackStep{};
    slots_[static_cast<size_t>(slot)].observed_this_step = false;
  }
}

bool TrackTable::observe(const AgentObservation& obs) {
  if (!step_open_) begin_step();
  if (!tracks::track_is_finite(obs)) {
    ++counters_.rejected_non_finite;
    return false;
  }
  const float dx = obs.x - config_.center.x;
  const float dy = obs.y - config_.center.y;
  const float distance2 = dx * dx + dy * dy;
  int slot = find(obs.id);
  if (slot >= 0 && slots_[static_cast<size_t>(slot)].observed_this_step) {
    ++counters_.rejected_duplicate;
    return false;
  }
  if (slot < 0) {
    slot = allocate_slot(obs, distance2);
    if (slot < 0) return false;
  }
  Slot& s = slots_[static_cast<size_t>(slot)];
  s.type = obs.type;
  s.length = obs.length;
  s.width = obs.width;
  s.observed_this_step = true;
  s.missing_steps = 0;
  s.distance2 = distance2;
  TrackStep& c = cell(slot, ring_index(step_));
  c.motion = {{obs.x, obs.y}, {obs.v_x, obs.v_y}, true};
  c.heading = obs.theta;
  c.length = obs.length;
  c.width = obs.width;
  ++counters_.accepted;
  return true;
}

void TrackTable::end_step() {
  if (!step_open_) return;
  step_open_ = false;
  for (int slot = 0; slot < config_.capacity; ++slot) {
    Slot& s = slots_[static_cast<size_t>(slot)];
    if (!s.live || s.observed_this_step) continue;
    if (++s.missing_steps > config_.max_missing_steps) {
      ++counters_.evicted_missing;
      release_slot(slot);
    }
  }
  if (live_list_dirty_) rebuild_live_list();
}

void TrackTable::history(int slot, std::span<TrackStep> out) const {
  const auto h = static_cast<uint64_t>(config_.history_steps);
  const size_t n = out.size() < h ? out.size() : static_cast<size_t>(h);
  for (size_t i = 0; i < n; ++i) {
    // out[n-1] is the current step, out[0] the oldest of the window.
    const uint64_t back = static_cast<uint64_t>(n - 1 - i);
    if (back >= step_) {
      out[i] = TrackStep{};  // before the first step
      continue;
    }
    out[i] = cell(slot, ring_index(step_ - back));
  }
}

const TrackStep* TrackTable::newest(int slot) const {
  const auto h = static_cast<uint64_t>(config_.history_steps);
  for (uint64_t back = 0; back < h && back < step_; ++back) {
    const TrackStep& c = cell(slot, ring_index(step_ - back));
    if (c.motion.valid) return &c;
  }
  return nullptr;
}

int TrackTable::find(uint32_t track_id) const {
  const size_t mask = index_keys_.size() - 1;
  for (size_t i = mix(track_id) & mask;; i = (i + 1) & mask) {
    if (index_keys_[i] == track_id) return index_slots_[i];
    if (index_keys_[i] == kEmptyKey) return -1;
  }
}

int TrackTable::allocate_slot(const AgentObservation& obs, float distance2) {
  int slot = -1;
  if (!free_slots_.empty()) {
    slot = free_slots_.back();
    free_slots_.pop_back();
  } else {
    const int victim = capacity_victim(distance2);
    if (victim < 0) {
      ++counters_.rejected_capacity;
      return -1;
    }
    release_slot(victim);
    ++counters_.evicted_for_capacity;
    slot = free_slots_.back();
    free_slots_.pop_back();
  }
  Slot& s = slots_[static_cast<size_t>(slot)];
  s = Slot{};
  s.track_id = obs.id;
  s.live = true;
  for (int r = 0; r < config_.history_steps; ++r) cell(slot, r) = TrackStep{};
  index_insert(obs.id, slot);
  ++live_count_;
  ++counters_.created;
  rebuild_live_list();
  return slot;
}

int TrackTable::capacity_victim(float new_distance2) const {
  // A track unseen in this step is less relevant than any seen one: the most
  // stale goes first, the farthest among equally stale.
  int stale = -1;
  int farthest = -1;
  for (const int s : live_list_) {
    const Slot& c = slots_[static_cast<size_t>(s)];
    if (!c.observed_this_step) {
      if (stale < 0 || c.missing_steps > slots_[static_cast<size_t>(stale)].missing_steps ||
          (c.missing_steps == slots_[static_cast<size_t>(stale)].missing_steps &&
           c.distance2 > slots_[static_cast<size_t>(stale)].distance2)) {
        stale = s;
      }
    } else if (farthest < 0 || c.distance2 > slots_[static_cast<size_t>(farthest)].distance2) {
      farthest = s;
    }
  }
  if (stale >= 0) return stale;
  if (farthest >= 0 && slots_[static_cast<size_t>(farthest)].distance2 > new_distance2) {
    return farthest;
  }
  return -1;
}

void TrackTable::release_slot(int slot) {
  Slot& s = slots_[static_cast<size_t>(slot)];
  index_erase(s.track_id);
  s.live = false;
  free_slots_.push_back(slot);
  --live_count_;
  live_list_dirty_ = true;
}

void TrackTable::rebuild_live_list() {
  live_list_.clear();
  for (int slot = 0; slot < config_.capacity; ++slot) {
    if (slots_[static_cast<size_t>(slot)].live) live_list_.push_back(slot);
  }
  live_list_dirty_ = false;
}

void TrackTable::index_insert(uint32_t track_id, int slot) {
  const size_t mask = index_keys_.size() - 1;
  size_t i = mix(track_id) & mask;
  while (index_keys_[i] != kEmptyKey) i = (i + 1) & mask;
  index_keys_[i] = track_id;
  index_slots_[i] = slot;
}

// Linear probing with backward-shift deletion: no tombstones, so lookups stay
// short however long the table runs.
void TrackTable::index_erase(uint32_t track_id) {
  const size_t mask = index_keys_.size() - 1;
  size_t i = mix(track_id) & mask;
  while (index_keys_[i] != track_id) {
    if (index_keys_[i] == kEmptyKey) return;
    i = (i + 1) & mask;
  }
  size_t hole = i;
  for (size_t j = (hole + 1) & mask; index_keys_[j] != kEmptyKey; j = (j + 1) & mask) {
    const size_t home = mix(index_keys_[j]) & mask;
    // Move j into the hole if its home is not cyclically in (hole, j].
    const bool home_in_range = hole <= j ? (hole < home && home <= j) : (hole < home || home <= j);
    if (!home_in_range) {
      index_keys_[hole] = index_keys_[j];
      index_slots_[hole] = index_slots_[j];
      hole = j;
    }
  }
  index_keys_[hole] = kEmptyKey;
  index_slots_[hole] = -1;
}

}  // namespace i2x::runtime
