#include "i2x/payload/prediction_receiver.h"

#include <algorithm>
#include <cstdint>
#include <vector>

#include "curve_coding.h"
#include "fragment_reader.h"
#include "prediction_generated.h"
#include "wire_units.h"

namespace i2x::payload {
namespace {

// Smallest FlatBuffer with an identifier: root offset + identifier.
constexpr size_t kMinBytes = 8;
// Times become int64 nanoseconds in SignalSnapshot: anything later than 2262
// would overflow.
constexpr uint64_t kMaxTimeMs = INT64_MAX / 1'000'000;

// Positive when `a` is a later cycle than `b` (serial-number arithmetic, so
// the counter may wrap).
int32_t cycle_diff(uint32_t a, uint32_t b) { return static_cast<int32_t>(a - b); }

FragmentStatus check_signal(const fb::Signal* signal) {
  if (signal == nullptr || signal->groups() == nullptr) return FragmentStatus::kAccepted;
  uint32_t seen = 0;
  for (const fb::SignalGroup* g : *signal->groups()) {
    if (g->group_id() < 1 || g->group_id() > io::kMaxSignalGroups || g->event_state() > 9 ||
        g->color() > 3 || g->movement() > 6) {
      return FragmentStatus::kOutOfRange;
    }
    const uint32_t bit = 1u << (g->group_id() - 1);
    if ((seen & bit) != 0) return FragmentStatus::kOutOfRange;
    seen |= bit;
  }
  return FragmentStatus::kAccepted;
}

curve::DecodeContext curve_context(const fb::Prediction& p, const curve::AgentRecord& r) {
  return {int64_t{r.x_cm} * 10, int64_t{r.y_cm} * 10, p.resolution_mm(), p.horizon_steps(),
          static_cast<int>(p.scene_probabilities()->size())};
}

// An agent in PathCoding.Modes: one Mode table per scene at most.
bool modes_in_range(const fb::Prediction& p, const fb::Agent& a, uint32_t scenes) {
  if (a.modes() == nullptr || a.modes()->size() > scenes) return false;
  uint32_t scenes_seen = 0;
  for (const fb::Mode* m : *a.modes()) {
    if (m->scene() >= scenes || m->stride() == 0 || m->deltas() == nullptr ||
        (scenes_seen & (1u << m->scene())) != 0) {
      return false;
    }
    scenes_seen |= 1u << m->scene();
    const uint32_t n = m->deltas()->size();
    uint32_t points = 0;
    if (m->coding() == fb::DeltaCoding::Step && n % 2 == 0) {
      points = n / 2;
    } else if (m->coding() == fb::DeltaCoding::Acceleration && n >= 2) {
      points = n - 1;
    } else {
      return false;
    }
    if (points * m->stride() > p.horizon_steps()) return false;
  }
  return true;
}

// PathCoding.Curve: every record whole, its stream decodable, ids distinct.
FragmentStatus check_records(const fb::Prediction& p, const ReceiverConfig& config) {
  if (p.agents() != nullptr) return FragmentStatus::kOutOfRange;
  if (p.agent_records() == nullptr) return FragmentStatus::kAccepted;
  const std::span<const uint8_t> bytes(p.agent_records()->data(), p.agent_records()->size());
  size_t pos = 0;
  int count = 0;
  while (pos < bytes.size()) {
    const size_t start = pos;
    curve::AgentRecord r;
    if (!curve::read_record(bytes, &pos, &r)) return FragmentStatus::kOutOfRange;
    if (++count > config.max_agents) return FragmentStatus::kTooManyAgents;
    if (r.type > static_cast<uint8_t>(fb::AgentType::MAX) ||
        !curve::decode_agent(r.stream, curve_context(p, r), nullptr)) {
      return FragmentStatus::kOutOfRange;
    }
    curve::AgentRecord earlier;
    for (size_t q = 0; q < start;) {
      curve::read_record(bytes, &q, &earlier);  // read once already
      if (earlier.track_id == r.track_id) return FragmentStatus::kDuplicateAgent;
    }
  }
  return FragmentStatus::kAccepted;
}

FragmentStatus check_agents(const fb::Prediction& p, const ReceiverConfig& config) {
  if (p.path_coding() == fb::PathCoding::Curve) return check_records(p, config);
  if (p.path_coding() != fb::PathCoding::Modes || p.agent_records() != nullptr) {
    return FragmentStatus::kOutOfRange;
  }
  if (p.agents() == nullptr) return FragmentStatus::kAccepted;
  if (p.agents()->size() > static_cast<uint32_t>(config.max_agents)) {
    return FragmentStatus::kTooManyAgents;
  }
  const uint32_t scenes = p.scene_probabilities()->size();
  for (uint32_t i = 0; i < p.agents()->size(); ++i) {
    const fb::Agent* a = p.agents()->Get(i);
    if (static_cast<uint8_t>(a->type()) > static_cast<uint8_t>(fb::AgentType::MAX)) {
      return FragmentStatus::kOutOfRange;
    }
    if (!modes_in_range(p, *a, scenes)) return FragmentStatus::kOutOfRange;
    for (uint32_t j = 0; j < i; ++j) {
      if (p.agents()->Get(j)->track_id() == a->track_id()) return FragmentStatus::kDuplicateAgent;
    }
  }
  return FragmentStatus::kAccepted;
}

}  // namespace

namespace detail {

FragmentStatus check(std::span<const uint8_t> bytes, const ReceiverConfig& config,
                     const fb::Prediction** out) {
  if (bytes.size() < kMinBytes) return FragmentStatus::kTooShort;
  if (bytes.size() > config.max_fragment_bytes) return FragmentStatus::kOversized;
  if (!flatbuffers::BufferHasIdentifier(bytes.data(), fb::PredictionIdentifier())) {
    return FragmentStatus::kBadIdentifier;
  }
  flatbuffers::Verifier verifier(bytes.data(), bytes.size(), /*max_depth=*/16,
                                 /*max_tables=*/100000);
  if (!fb::VerifyPredictionBuffer(verifier)) return FragmentStatus::kVerifyFailed;
  const fb::Prediction* p = fb::GetPrediction(bytes.data());
  if (p->time_ms() > kMaxTimeMs || p->fragment_count() < 1 || p->fragment_count() > kMaxFragments ||
      p->fragment_index() >= p->fragment_count() || p->dt_ms() == 0 || p->horizon_steps() == 0 ||
      p->horizon_steps() > config.max_steps || p->resolution_mm() == 0 ||
      p->scene_probabilities() == nullptr || p->scene_probabilities()->size() == 0 ||
      p->scene_probabilities()->size() > static_cast<uint32_t>(config.max_modes)) {
    return FragmentStatus::kOutOfRange;
  }
  if (const FragmentStatus s = check_signal(p->signal()); s != FragmentStatus::kAccepted) return s;
  if (const FragmentStatus s = check_agents(*p, config); s != FragmentStatus::kAccepted) return s;
  *out = p;
  return FragmentStatus::kAccepted;
}

void read_signal(const fb::Prediction& p, io::SignalSnapshot* out) {
  *out = io::SignalSnapshot{};
  out->time_ns = static_cast<int64_t>(p.time_ms()) * 1'000'000;
  const fb::Signal* s = p.signal();
  if (s == nullptr) return;
  out->controller_stale = s->controller_stale();
  out->age_ns = s->age_ms() < 0 ? -1 : int64_t{s->age_ms()} * 1'000'000;
  if (s->groups() == nullptr) return;
  for (const fb::SignalGroup* g : *s->groups()) {
    io::SignalGroupState& state = out->groups[static_cast<size_t>(g->group_id() - 1)];
    state.group_id = g->group_id();
    state.event_state = static_cast<io::EventState>(g->event_state());
    state.color = static_cast<io::SignalColor>(g->color());
    state.movement = static_cast<io::Movement>(g->movement());
    state.likely_end_s = wire::from_ds(g->likely_end_ds());
    state.min_end_s = wire::from_ds(g->min_end_ds());
    state.max_end_s = wire::from_ds(g->max_end_ds());
    state.updated_ns = out->time_ns;
  }
}

AgentCursor::AgentCursor(const fb::Prediction& p) : p_(&p) {
  if (p.path_coding() == fb::PathCoding::Curve) {
    if (p.agent_records() != nullptr)
      records_ = {p.agent_records()->data(), p.agent_records()->size()};
  } else if (p.agents() != nullptr) {
    tables_ = p.agents()->size();
  }
}

bool AgentCursor::next(AgentRef* out) {
  if (p_->path_coding() == fb::PathCoding::Curve) {
    if (pos_ >= records_.size() || !curve::read_record(records_, &pos_, &out->record)) return false;
    out->table = nullptr;
    out->track_id = out->record.track_id;
    return true;
  }
  if (index_ >= tables_) return false;
  out->table = p_->agents()->Get(index_++);
  out->track_id = out->table->track_id();
  return true;
}

uint32_t agent_count(const fb::Prediction& p) {
  AgentCursor cursor(p);
  AgentRef a;
  uint32_t n = 0;
  while (cursor.next(&a)) ++n;
  return n;
}

void read_agent(const AgentRef& ref, const fb::Prediction& p, ReceivedAgent* out) {
  out->fragment_index = p.fragment_index();
  if (ref.table == nullptr) {
    const curve::AgentRecord& r = ref.record;
    out->track_id = r.track_id;
    out->type = static_cast<AgentType>(r.type);
    out->pose.position = {static_cast<float>(r.x_cm) / 100.0f, static_cast<float>(r.y_cm) / 100.0f};
    out->pose.heading_rad = wire::from_bam(r.heading_bam);
    out->pose.speed_m_s = static_cast<float>(r.speed_cm_s) / 100.0f;
    // check() decoded this stream already: it cannot fail here.
    curve::decode_agent(r.stream, curve_context(p, r), out);
    return;
  }
  const fb::Agent& a = *ref.table;
  const int resolution_mm = p.resolution_mm();
  out->track_id = a.track_id();
  out->type = static_cast<AgentType>(a.type());
  out->pose.position = {static_cast<float>(a.x_cm()) / 100.0f,
                        static_cast<float>(a.y_cm()) / 100.0f};
  out->pose.heading_rad = wire::from_bam(a.heading_bam());
  out->pose.speed_m_s = static_cast<float>(a.speed_cm_s()) / 100.0f;
  out->num_modes = static_cast<int>(a.modes()->size());
  for (int m = 0; m < out->num_modes; ++m) {
    const fb::Mode* mode = a.modes()->Get(static_cast<uint32_t>(m));
    ReceivedMode& r = out->modes[static_cast<size_t>(m)];
    r.scene = mode->scene();
    r.probability = static_cast<float>(mode->probability()) / 255.0f;
    r.stride = mode->stride();
    r.curve_degree = -1;
    const auto& d = *mode->deltas();
    const bool acceleration = mode->coding() == fb::DeltaCoding::Acceleration;
    r.num_points = static_cast<int>(acceleration ? d.size() - 1 : d.size() / 2);
    int64_t x_mm = int64_t{a.x_cm()} * 10;
    int64_t y_mm = int64_t{a.y_cm()} * 10;
    int64_t step_x = 0;
    int64_t step_y = 0;
    for (int j = 0; j < r.num_points; ++j) {
      const auto u = static_cast<uint32_t>(j);
      if (!acceleration) {
        step_x = d.Get(2 * u);
        step_y = d.Get(2 * u + 1);
      } else if (j == 0) {
        step_x = d.Get(0);
        step_y = d.Get(1);
      } else {
        step_x += wire::low_nibble(d.Get(u + 1));
        step_y += wire::high_nibble(d.Get(u + 1));
      }
      x_mm += step_x * resolution_mm;
      y_mm += step_y * resolution_mm;
      r.points[static_cast<size_t>(j)] = {static_cast<float>(static_cast<double>(x_mm) / 1000.0),
                                          static_cast<float>(static_cast<double>(y_mm) / 1000.0)};
    }
  }
}

}  // namespace detail

using detail::check;

const char* fragment_status_name(FragmentStatus status) {
  static constexpr std::array<const char*, kFragmentStatusCount> kNames{
      "accepted",      "too_short",    "oversized",       "bad_identifier",
      "verify_failed", "out_of_range", "too_many_agents", "duplicate_agent",
      "inconsistent",  "stale",        "duplicate",       "too_many_sources"};
  const auto i = static_cast<size_t>(status);
  return i < kNames.size() ? kNames[i] : "unknown";
}

const ReceivedMode* mode_in_scene(const ReceivedAgent& agent, int scene) {
  for (int m = 0; m < agent.num_modes; ++m) {
    if (agent.modes[static_cast<size_t>(m)].scene == scene)
      return &agent.modes[static_cast<size_t>(m)];
  }
  return nullptr;
}

FragmentStatus verify_fragment(std::span<const uint8_t> bytes, const ReceiverConfig& config) {
  const fb::Prediction* p = nullptr;
  return check(bytes, config, &p);
}

struct PredictionReceiver::Impl {
  struct Slot {
    bool in_use = false;
    int64_t first_seen_ns = 0;
    int num_agents = 0;
    ReceivedCycle cycle;
    std::vector<ReceivedAgent> agents;
  };
  struct Seen {
    uint32_t cycle = 0;
    uint64_t time_ms = 0;
    int64_t local_ns = 0;  // when it completed here
  };
  struct Source {
    bool in_use = false;
    uint32_t rsu_id = 0;
    int64_t last_heard_ns = 0;
    bool has_newest = false, has_candidate = false;
    Seen newest, candidate;
    std::array<Seen, kRecentDelivered> delivered{};
    int delivered_count = 0, next_delivered = 0;
  };

  ReceiverConfig config;
  CycleHandler on_cycle;
  ReceiverCounters counters;
  std::array<Slot, kMaxCyclesInFlight> slots;
  std::array<Source, kMaxSources> sources;
  int n_slots;

  Impl(const ReceiverConfig& c, CycleHandler handler)
      : config(c),
        on_cycle(std::move(handler)),
        n_slots(std::clamp(c.cycles_in_flight, 1, kMaxCyclesInFlight)) {
    config.max_modes = std::clamp(config.max_modes, 1, kMaxModes);
    config.max_steps = std::clamp(config.max_steps, 1, kMaxFutureSteps);
    config.max_agents = std::max(config.max_agents, 0);
    config.jump_slack_ms = std::clamp<int64_t>(config.jump_slack_ms, 0, 86'400'000);
    for (int i = 0; i < n_slots; ++i) {
      slots[static_cast<size_t>(i)].agents.resize(static_cast<size_t>(config.max_agents));
    }
  }

  void deliver(Slot& slot, int64_t now_ns) {
    ReceivedCycle& c = slot.cycle;
    c.complete = c.fragments_received ==
                 (c.fragment_count >= 64 ? ~uint64_t{0} : (uint64_t{1} << c.fragment_count) - 1);
    c.agents = {slot.agents.data(), static_cast<size_t>(slot.num_agents)};
    ++(c.complete ? counters.cycles_complete : counters.cycles_incomplete);
    if (Source* src = find_source(c.rsu_id))
      note_delivered(*src, {c.cycle, c.time_ms, now_ns}, c.complete);
    if (on_cycle) on_cycle(c);
    slot.in_use = false;
  }

  Source* find_source(uint32_t rsu) {
    for (Source& s : sources) {
      if (s.in_use && s.rsu_id == rsu) return &s;
    }
    return nullptr;
  }

  // `b` is the cycle after `a`: both counter and time ahead, by no more than
  // the time that passed here (plus slack); no RSU runs faster than 100 Hz.
  bool follows(const Seen& a, const Seen& b) const {
    constexpr int64_t kMinPeriodMs = 10;
    const int32_t d = cycle_diff(b.cycle, a.cycle);
    if (d <= 0) return false;
    int64_t elapsed_ns = 0;  // the caller's clock: saturate rather than trust it
    if (__builtin_sub_overflow(b.local_ns, a.local_ns, &elapsed_ns)) {
      elapsed_ns = b.local_ns > a.local_ns ? INT64_MAX : 0;
    }
    const int64_t allowed_ms = std::max<int64_t>(0, elapsed_ns / 1'000'000) + config.jump_slack_ms;
    // Both times are at most kMaxTimeMs (check()): the difference cannot overflow.
    const int64_t dt_ms = static_cast<int64_t>(b.time_ms) - static_cast<int64_t>(a.time_ms);
    return int64_t{d} * kMinPeriodMs <= allowed_ms && dt_ms >= -config.jump_slack_ms &&
           dt_ms <= allowed_ms;
  }

  void note_delivered(Source& s, const Seen& c, bool complete) {
    s.delivered[static_cast<size_t>(s.next_delivered)] = c;
    s.next_delivered = (s.next_delivered + 1) % kRecentDelivered;
    s.delivered_count = std::min(s.delivered_count + 1, kRecentDelivered);
    if (!complete) return;  // a partial cycle is no proof of where the stream is
    if (!s.has_newest || follows(s.newest, c)) {
      s.has_newest = true;
      s.newest = c;
      s.has_candidate = false;
      return;
    }
    const int32_t behind = cycle_diff(s.newest.cycle, c.cycle);
    if (behind >= 0 && behind < kStaleWindowCycles && c.time_ms <= s.newest.time_ms) {
      return;  // a late cycle inside the window: the newest stays
    }
    ++counters.cycles_out_of_sequence;
    if (s.has_candidate && follows(s.candidate, c)) {
      ++counters.newest_reanchored;
      s.newest = c;
      s.has_candidate = false;
      return;
    }
    s.has_candidate = true;
    s.candidate = c;
  }

  bool is_stale(const Source& s, const fb::Prediction& p) const {
    for (int i = 0; i < s.delivered_count; ++i) {
      const Seen& d = s.delivered[static_cast<size_t>(i)];
      if (d.cycle == p.cycle() && d.time_ms == p.time_ms()) return true;
    }
    if (!s.has_newest) return false;
    // Behind in counter and time, but not so far that it may be a restarted
    // RSU (or a forged newest): counter and time both older is too late.
    const int32_t behind = cycle_diff(s.newest.cycle, p.cycle());
    return behind >= 0 && behind < kStaleWindowCycles && p.time_ms() <= s.newest.time_ms;
  }

  Slot* find_slot(uint32_t rsu, uint32_t cycle) {
    for (int i = 0; i < n_slots; ++i) {
      Slot& s = slots[static_cast<size_t>(i)];
      if (s.in_use && s.cycle.rsu_id == rsu && s.cycle.cycle == cycle) return &s;
    }
    return nullptr;
  }

  Slot& free_slot(int64_t now_ns) {
    Slot* oldest = nullptr;
    for (int i = 0; i < n_slots; ++i) {
      Slot& s = slots[static_cast<size_t>(i)];
      if (!s.in_use) return s;
      if (oldest == nullptr || s.first_seen_ns < oldest->first_seen_ns) oldest = &s;
    }
    deliver(*oldest, now_ns);  // evicted before it completed
    return *oldest;
  }

  // The RSU's entry; a new RSU takes a free entry, or the one heard from
  // longest ago once that is silent for source_forget_ns (a vehicle drives
  // past one RSU after another).
  Source* source(uint32_t rsu, int64_t now_ns) {
    Source* unused = nullptr;
    Source* quietest = nullptr;
    for (Source& s : sources) {
      if (s.in_use && s.rsu_id == rsu) return &s;
      if (!s.in_use && unused == nullptr) unused = &s;
      if (s.in_use && (quietest == nullptr || s.last_heard_ns < quietest->last_heard_ns)) {
        quietest = &s;
      }
    }
    if (unused != nullptr) return unused;
    if (now_ns - quietest->last_heard_ns > config.source_forget_ns) {
      *quietest = Source{};
      return quietest;
    }
    return nullptr;
  }

  FragmentStatus accept(std::span<const uint8_t> bytes, int64_t now_ns) {
    expire(now_ns);
    const fb::Prediction* p = nullptr;
    const FragmentStatus status = place(bytes, now_ns, &p);
    ++counters.fragments[static_cast<size_t>(status)];
    return status;
  }

  FragmentStatus place(std::span<const uint8_t> bytes, int64_t now_ns, const fb::Prediction** pp) {
    if (const FragmentStatus s = check(bytes, config, pp); s != FragmentStatus::kAccepted) return s;
    const fb::Prediction& p = **pp;
    Source* src = source(p.rsu_id(), now_ns);
    if (src == nullptr) return FragmentStatus::kTooManySources;

    Slot* slot = find_slot(p.rsu_id(), p.cycle());
    if (slot == nullptr) {
      // See "Which cycles are stale" in the header.
      if (src->in_use && is_stale(*src, p)) return FragmentStatus::kStale;
    } else {
      const ReceivedCycle& c = slot->cycle;
      if (p.fragment_count() != c.fragment_count || p.time_ms() != c.time_ms ||
          p.horizon_steps() != c.horizon_steps ||
          static_cast<int>(p.scene_probabilities()->size()) != c.num_scenes ||
          static_cast<float>(p.dt_ms()) / 1000.0f != c.dt_s ||
          static_cast<float>(p.resolution_mm()) / 1000.0f != c.resolution_m) {
        return FragmentStatus::kInconsistent;
      }
      if ((c.fragments_received & (uint64_t{1} << p.fragment_index())) != 0) {
        return FragmentStatus::kDuplicate;
      }
    }
    const uint32_t n_new = detail::agent_count(p);
    if (slot != nullptr) {
      if (slot->num_agents + static_cast<int>(n_new) > config.max_agents) {
        return FragmentStatus::kTooManyAgents;
      }
      detail::AgentCursor cursor(p);
      detail::AgentRef ref;
      while (cursor.next(&ref)) {
        const uint32_t id = ref.track_id;
        for (int j = 0; j < slot->num_agents; ++j) {
          if (slot->agents[static_cast<size_t>(j)].track_id == id) {
            return FragmentStatus::kDuplicateAgent;
          }
        }
      }
    } else {
      slot = &free_slot(now_ns);
      start_cycle(p, now_ns, slot);
      if (!src->in_use) {
        *src = Source{};
        src->in_use = true;
        src->rsu_id = p.rsu_id();
      }
    }
    src->last_heard_ns = now_ns;
    detail::AgentCursor cursor(p);
    detail::AgentRef ref;
    while (cursor.next(&ref)) {
      detail::read_agent(ref, p, &slot->agents[static_cast<size_t>(slot->num_agents++)]);
    }
    slot->cycle.fragments_received |= uint64_t{1} << p.fragment_index();
    if (__builtin_popcountll(slot->cycle.fragments_received) == slot->cycle.fragment_count) {
      deliver(*slot, now_ns);
    }
    return FragmentStatus::kAccepted;
  }

  static void start_cycle(const fb::Prediction& p, int64_t now_ns, Slot* slot) {
    slot->in_use = true;
    slot->first_seen_ns = now_ns;
    slot->num_agents = 0;
    ReceivedCycle& c = slot->cycle;
    c.rsu_id = p.rsu_id();
    c.cycle = p.cycle();
    c.time_ms = p.time_ms();
    c.dt_s = static_cast<float>(p.dt_ms()) / 1000.0f;
    c.horizon_steps = p.horizon_steps();
    c.resolution_m = static_cast<float>(p.resolution_mm()) / 1000.0f;
    c.num_scenes = static_cast<int>(p.scene_probabilities()->size());
    c.scene_probabilities.fill(0.0f);
    for (int k = 0; k < c.num_scenes; ++k) {
      c.scene_probabilities[static_cast<size_t>(k)] =
          static_cast<float>(p.scene_probabilities()->Get(static_cast<uint32_t>(k))) / 255.0f;
    }
    detail::read_signal(p, &c.signal);
    c.fragment_count = p.fragment_count();
    c.fragments_received = 0;
    c.complete = false;
    c.agents = {};
  }

  void expire(int64_t now_ns) {
    for (int i = 0; i < n_slots; ++i) {
      Slot& s = slots[static_cast<size_t>(i)];
      if (s.in_use && now_ns - s.first_seen_ns > config.assembly_timeout_ns) deliver(s, now_ns);
    }
  }
};

PredictionReceiver::PredictionReceiver(const ReceiverConfig& config, CycleHandler on_cycle)
    : impl_(std::make_unique<Impl>(config, std::move(on_cycle))) {}
PredictionReceiver::~PredictionReceiver() = default;

FragmentStatus PredictionReceiver::accept(std::span<const uint8_t> bytes, int64_t now_ns) {
  return impl_->accept(bytes, now_ns);
}
void PredictionReceiver::expire(int64_t now_ns) { impl_->expire(now_ns); }
const ReceiverCounters& PredictionReceiver::counters() const { return impl_->counters; }

}  // namespace i2x::payload
