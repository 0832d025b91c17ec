#include "i2x/payload/prediction_encoder.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "curve_coding.h"
#include "fixed_arena_allocator.h"
#include "prediction_generated.h"
#include "wire_units.h"

namespace i2x::payload {
namespace {

// Bytes an agent may need in a fragment beyond its size built alone: its
// offset in the agents vector plus alignment padding.
constexpr size_t kPerAgentSlack = 8;
// Root offset, identifier and alignment of the fragment itself.
constexpr size_t kPerFragmentSlack = 16;
// Fragment count is patched in after all fragments are built.
constexpr uint8_t kFragmentCountPlaceholder = 0xFF;
// Bounds the per-fragment offset table on the stack; the planner never puts more in one.
constexpr int kMaxAgentsPerFragment = 256;

// Room for the largest agent (kMaxModes x kMaxFutureSteps in Step coding, about
// 1.6 kB) several times over, so a builder never outgrows its arena.
constexpr size_t kAgentArenaBytes = 16384;

bool finite(Point p) { return std::isfinite(p.x) && std::isfinite(p.y); }

// Positions travel as int32 centimetres; anything farther is not a track.
bool plausible(Point p) { return finite(p) && std::fabs(p.x) < 1e6f && std::fabs(p.y) < 1e6f; }

// A Curve agent's coarsest-level stream up to this size is kept from the
// reserve pass for its fragment (most are 10-30 bytes), so it is not encoded
// again when the agent is sent at that level.
constexpr size_t kCoarsestStreamCap = 64;

// Size of a detail level the coding cannot carry: never fits a fragment.
constexpr size_t kUnsendable = std::numeric_limits<size_t>::max() / 4;

}  // namespace

bool parse_path_coding(std::string_view name, PathCoding* out) {
  if (name == "modes") {
    *out = PathCoding::kModes;
  } else if (name == "curve") {
    *out = PathCoding::kCurve;
  } else {
    return false;
  }
  return true;
}

const char* path_coding_name(PathCoding coding) {
  return coding == PathCoding::kCurve ? "curve" : "modes";
}

struct PredictionEncoder::Impl {
  EncoderConfig config;
  bool ok = false;
  int resolution_mm = 100;
  detail::FixedArenaAllocator fragment_arena;
  detail::FixedArenaAllocator sizing_arena;
  flatbuffers::FlatBufferBuilder builder;
  flatbuffers::FlatBufferBuilder sizing;  // builds one agent alone to learn its size

  std::vector<uint8_t> fragments;  // kMaxFragments slots of config.mtu bytes
  std::array<size_t, kMaxFragments> fragment_sizes{};
  std::array<int, kMaxFragments + 1> fragment_begin{};  // into `order`
  int fragment_count = 0;

  std::vector<int> order;                // agent indices, priority order
  std::vector<float> priority_distance;  // per agent
  std::vector<int8_t> coarsest_level;    // per agent: the coarsest level its steps fit
  std::vector<std::array<size_t, kDetailLevels.size()>>
      size_at_level;                  // per agent, bytes at each DetailLevel
  std::vector<int8_t> level;          // per agent; -1 = not sent
  std::vector<size_t> reserve_after;  // per position in `order`
  // Curve: the stream of the agent last sized (scratch_owner = agent * 8 +
  // level, -1 none), the planned agents' streams, one fragment's records.
  mutable std::array<uint8_t, curve::kMaxBytes> curve_bytes{};
  mutable size_t curve_stream_size = 0;
  mutable int scratch_owner = -1;
  std::vector<uint8_t> streams;  // the cycle budget's worth
  size_t streams_used = 0;
  std::vector<size_t> stream_offset, stream_size;  // per agent
  std::vector<uint8_t> records;                    // one fragment
  std::vector<curve::Basis> bases;                 // per detail level
  std::vector<uint8_t> coarsest_streams;           // per agent, kCoarsestStreamCap bytes
  std::vector<uint8_t> coarsest_size;              // per agent; 0 = not kept

  explicit Impl(const EncoderConfig& c)
      : config(c),
        fragment_arena(std::min(c.mtu, kMaxMtu) + kAgentArenaBytes),
        sizing_arena(kAgentArenaBytes),
        builder(std::min(c.mtu, kMaxMtu) + kAgentArenaBytes, &fragment_arena, false),
        sizing(kAgentArenaBytes, &sizing_arena, false) {
    ok = c.num_modes >= 1 && c.num_modes <= kMaxModes && c.future_steps >= 1 &&
         c.future_steps <= kMaxFutureSteps && c.future_steps <= 255 && c.dt_s > 0.0f &&
         c.dt_s * 1000.0f <= 65535.0f && c.resolution_m >= 0.001f && c.resolution_m <= 65.0f &&
         c.mtu >= 256 && c.mtu <= kMaxMtu && c.max_agents >= 1 && c.num_conflict_zones >= 0 &&
         c.num_conflict_zones <= static_cast<int>(c.conflict_zones.size()) &&
         (c.coding == PathCoding::kModes || c.coding == PathCoding::kCurve);
    if (!ok) return;
    // Every field on the wire, defaults included: fragments all have one
    // layout, and tools can patch any field in place.
    builder.ForceDefaults(true);
    sizing.ForceDefaults(true);
    resolution_mm = static_cast<int>(std::lround(c.resolution_m * 1000.0f));
    const auto n = static_cast<size_t>(c.max_agents);
    fragments.resize(static_cast<size_t>(kMaxFragments) * c.mtu);
    order.resize(n);
    priority_distance.resize(n);
    size_at_level.resize(n);
    coarsest_level.resize(n);
    level.resize(n);
    reserve_after.resize(n + 1);
    if (c.coding == PathCoding::kCurve) {
      streams.resize(std::min(c.cycle_byte_budget, kMaxFragments * c.mtu));
      stream_offset.resize(n);
      stream_size.resize(n);
      records.resize(c.mtu);
      coarsest_streams.resize(n * kCoarsestStreamCap);
      coarsest_size.resize(n);
      bases.resize(kDetailLevels.size());
      for (size_t l = 0; l < kDetailLevels.size(); ++l) {
        curve::make_basis(c.future_steps / effective(kDetailLevels[l]).stride, &bases[l]);
      }
    }
  }

  float distance_to_conflict(Point p) const {
    if (config.num_conflict_zones == 0) return std::hypot(p.x, p.y);
    float best = std::numeric_limits<float>::max();
    for (int z = 0; z < config.num_conflict_zones; ++z) {
      const ConflictZone& zone = config.conflict_zones[static_cast<size_t>(z)];
      const float d = std::hypot(p.x - zone.centre.x, p.y - zone.centre.y) - zone.radius_m;
      best = std::min(best, std::max(d, 0.0f));
    }
    return best;
  }

  bool agent_valid(const AgentPrediction& a) const {
    if (!plausible(a.pose.position) || !std::isfinite(a.pose.heading_rad) ||
        !std::isfinite(a.pose.speed_m_s)) {
      return false;
    }
    for (int k = 0; k < config.num_modes; ++k) {
      const ModePrediction& m = a.modes[static_cast<size_t>(k)];
      if (!std::isfinite(m.probability)) return false;
      for (int t = 0; t < config.future_steps; ++t) {
        if (!plausible(m.points[static_cast<size_t>(t)])) return false;
      }
    }
    return true;
  }

  // True when every step of the agent's modes at `detail` (from its pose, then
  // point to point) fits the Step coding's byte per axis. Steps are taken in
  // closed loop from reconstructed points, which lie within half a unit of the
  // true ones, hence the half-unit margin.
  bool steps_fit(const AgentPrediction& a, DetailLevel detail) const {
    const double limit_m = (127.0 - 0.5) * resolution_mm * 1e-3;
    const int n_points = config.future_steps / detail.stride;
    for (int k = 0; k < config.num_modes; ++k) {
      const ModePrediction& m = a.modes[static_cast<size_t>(k)];
      double x = a.pose.position.x, y = a.pose.position.y;
      for (int j = 0; j < n_points; ++j) {
        const Point& p = m.points[static_cast<size_t>((j + 1) * detail.stride - 1)];
        if (std::abs(p.x - x) > limit_m || std::abs(p.y - y) > limit_m) return false;
        x = p.x;
        y = p.y;
      }
    }
    return true;
  }

  // One agent as an Agent table (PathCoding::kModes).
  flatbuffers::Offset<fb::Agent> build_agent(flatbuffers::FlatBufferBuilder& fbb,
                                             const AgentPrediction& a, DetailLevel detail) const {
    const std::array<int, kMaxModes> by_probability = modes_by_probability(a);
    const int n_modes = std::min(detail.max_modes, config.num_modes);
    const int n_points = config.future_steps / detail.stride;
    const int32_t x_cm = wire::to_cm(a.pose.position.x);
    const int32_t y_cm = wire::to_cm(a.pose.position.y);

    std::array<flatbuffers::Offset<fb::Mode>, kMaxModes> modes{};
    std::array<int8_t, 2 * kMaxFutureSteps> deltas{};
    for (int m = 0; m < n_modes; ++m) {
      const int k = by_probability[static_cast<size_t>(m)];
      const ModePrediction& mode = a.modes[static_cast<size_t>(k)];
      const auto point = [&](int j) -> const Point& {
        return mode.points[static_cast<size_t>((j + 1) * detail.stride - 1)];
      };
      size_t n_bytes = encode_acceleration(point, n_points, x_cm, y_cm, deltas);
      fb::DeltaCoding coding = fb::DeltaCoding::Acceleration;
      if (n_bytes == 0) {
        n_bytes = encode_steps(point, n_points, x_cm, y_cm, deltas);
        coding = fb::DeltaCoding::Step;
      }
      const auto deltas_offset = fbb.CreateVector(deltas.data(), n_bytes);
      modes[static_cast<size_t>(m)] =
          fb::CreateMode(fbb, static_cast<uint8_t>(k), wire::to_unit_byte(mode.probability),
                         static_cast<uint8_t>(detail.stride), coding, deltas_offset);
    }
    const auto modes_offset = fbb.CreateVector(modes.data(), static_cast<size_t>(n_modes));
    // Without path_coding (its default, Modes), so these fragments keep the
    // bytes they had before Curve existed.
    fb::AgentBuilder b(fbb);
    b.add_modes(modes_offset);
    b.add_y_cm(y_cm);
    b.add_x_cm(x_cm);
    b.add_track_id(a.track_id);
    b.add_speed_cm_s(wire::to_cm_s(a.pose.speed_m_s));
    b.add_heading_bam(wire::to_bam(a.pose.heading_rad));
    b.add_type(static_cast<fb::AgentType>(a.type));
    return b.Finish();
  }

  // The agent's modes at `detail` as one Curve stream in curve_bytes; 0 when
  // the coding cannot carry them (curve::encode_agent, which also gives the
  // sizes of the first m modes' streams in `prefix`).
  size_t encode_curve(const AgentPrediction& a, DetailLevel detail,
                      const std::array<int, kMaxModes>& by_probability, int32_t x_cm, int32_t y_cm,
                      std::array<size_t, kMaxModes + 1>* prefix = nullptr) const {
    curve::AgentInput in;
    in.origin_x_mm = int64_t{x_cm} * 10;
    in.origin_y_mm = int64_t{y_cm} * 10;
    in.resolution_mm = resolution_mm;
    in.stride = detail.stride;
    in.n_points = config.future_steps / detail.stride;
    in.n_modes = std::min(detail.max_modes, config.num_modes);
    for (int m = 0; m < in.n_modes; ++m) {
      const int k = by_probability[static_cast<size_t>(m)];
      const ModePrediction& mode = a.modes[static_cast<size_t>(k)];
      in.modes[static_cast<size_t>(m)] = {k, wire::to_unit_byte(mode.probability),
                                          &mode.points[static_cast<size_t>(detail.stride - 1)],
                                          detail.stride};
    }
    const curve::Basis* basis = nullptr;
    for (const curve::Basis& b : bases) {
      if (b.n == in.n_points) basis = &b;
    }
    curve_stream_size = curve::encode_agent(in, curve_bytes, basis, prefix);
    return curve_stream_size;
  }

  // Modes most probable first; ties keep the model's order. Insertion sort:
  // K is tiny, and std::stable_sort may allocate a buffer.
  std::array<int, kMaxModes> modes_by_probability(const AgentPrediction& a) const {
    std::array<int, kMaxModes> by_probability{};
    for (int k = 0; k < config.num_modes; ++k) {
      int i = k;
      for (; i > 0 &&
             a.modes[static_cast<size_t>(by_probability[static_cast<size_t>(i - 1)])].probability <
                 a.modes[static_cast<size_t>(k)].probability;
           --i) {
        by_probability[static_cast<size_t>(i)] = by_probability[static_cast<size_t>(i - 1)];
      }
      by_probability[static_cast<size_t>(i)] = k;
    }
    return by_probability;
  }

  // A lower bound on agent_size at `level_index` without encoding, or 0 when
  // there is none to give (Modes).
  size_t size_at_least(size_t level_index) const {
    if (config.coding != PathCoding::kCurve) return 0;
    const DetailLevel detail = effective(kDetailLevels[level_index]);
    return curve::record_size(
        curve::min_stream_bytes(std::min(detail.max_modes, config.num_modes)));
  }

  // Each step is taken from the previous *reconstructed* point, so the
  // quantisation error never accumulates along the path.
  template <typename PointAt>
  size_t encode_steps(const PointAt& point, int n_points, int32_t x_cm, int32_t y_cm,
                      std::span<int8_t> out) const {
    int64_t x_mm = int64_t{x_cm} * 10;
    int64_t y_mm = int64_t{y_cm} * 10;
    for (int j = 0; j < n_points; ++j) {
      const int8_t dx = wire::delta_units(point(j).x, x_mm, resolution_mm);
      const int8_t dy = wire::delta_units(point(j).y, y_mm, resolution_mm);
      x_mm += int64_t{dx} * resolution_mm;
      y_mm += int64_t{dy} * resolution_mm;
      out[static_cast<size_t>(2 * j)] = dx;
      out[static_cast<size_t>(2 * j + 1)] = dy;
    }
    return static_cast<size_t>(2 * n_points);
  }

  // The same closed loop on the change of the step. Returns 0 when a change
  // does not fit a nibble (or the first step a byte): then only Step coding is
  // exact.
  template <typename PointAt>
  size_t encode_acceleration(const PointAt& point, int n_points, int32_t x_cm, int32_t y_cm,
                             std::span<int8_t> out) const {
    int64_t x_mm = int64_t{x_cm} * 10;
    int64_t y_mm = int64_t{y_cm} * 10;
    int64_t step_x = 0;
    int64_t step_y = 0;
    for (int j = 0; j < n_points; ++j) {
      const int64_t want_x = wire::exact_units(point(j).x, x_mm, resolution_mm);
      const int64_t want_y = wire::exact_units(point(j).y, y_mm, resolution_mm);
      if (j == 0) {
        if (want_x < -128 || want_x > 127 || want_y < -128 || want_y > 127) return 0;
        out[0] = static_cast<int8_t>(want_x);
        out[1] = static_cast<int8_t>(want_y);
      } else {
        const int64_t ax = want_x - step_x;
        const int64_t ay = want_y - step_y;
        if (ax < -8 || ax > 7 || ay < -8 || ay > 7) return 0;
        out[static_cast<size_t>(j + 1)] =
            wire::pack_nibbles(static_cast<int>(ax), static_cast<int>(ay));
      }
      step_x = want_x;
      step_y = want_y;
      x_mm += step_x * resolution_mm;
      y_mm += step_y * resolution_mm;
    }
    return n_points == 0 ? 0 : static_cast<size_t>(n_points + 1);
  }

  // Bytes the agent adds to a fragment at `detail`: exact for a Curve record
  // (its stream is left in curve_bytes, owned by scratch_owner), an upper
  // bound for an Agent table.
  size_t agent_size(int agent, const AgentPrediction& a, size_t level_index) {
    const DetailLevel detail = effective(kDetailLevels[level_index]);
    if (config.coding == PathCoding::kCurve) {
      std::array<size_t, kMaxModes + 1> prefix{};
      const size_t n =
          encode_curve(a, detail, modes_by_probability(a), wire::to_cm(a.pose.position.x),
                       wire::to_cm(a.pose.position.y), &prefix);
      scratch_owner = n == 0 ? -1 : agent * 8 + static_cast<int>(level_index);
      // A level with the same points and fewer modes (L1 of L0) codes a
      // prefix of this stream: its size is known exactly (encode_agent).
      auto& sizes = size_at_level[static_cast<size_t>(agent)];
      for (size_t l = level_index + 1; l < kDetailLevels.size(); ++l) {
        const DetailLevel other = effective(kDetailLevels[l]);
        if (other.stride != detail.stride || other.max_modes > detail.max_modes || sizes[l] != 0) {
          continue;
        }
        const size_t m = prefix[static_cast<size_t>(other.max_modes)];
        sizes[l] = m == 0 ? kUnsendable : curve::record_size(m);
      }
      return n == 0 ? kUnsendable : curve::record_size(n);
    }
    sizing.Clear();
    build_agent(sizing, a, detail);
    return sizing.GetSize() + kPerAgentSlack;
  }

  // Keeps the Curve stream of an agent just planned at `level_index` for its
  // fragment (the planner usually sized it last, so it is not encoded again).
  // False only if the planner's bound is wrong (the streams of planned agents
  // fit the budget).
  bool keep_stream(int agent, const AgentPrediction& a, size_t level_index) {
    const auto ai = static_cast<size_t>(agent);
    const uint8_t* bytes = curve_bytes.data();
    size_t len = curve_stream_size;
    if (scratch_owner != agent * 8 + static_cast<int>(level_index)) {
      if (level_index == kDetailLevels.size() - 1 && coarsest_size[ai] != 0) {
        bytes = &coarsest_streams[ai * kCoarsestStreamCap];
        len = coarsest_size[ai];
      } else {
        agent_size(agent, a, level_index);
        len = curve_stream_size;
      }
    }
    if (streams_used + len > streams.size()) return false;
    stream_offset[ai] = streams_used;
    stream_size[ai] = len;
    std::memcpy(streams.data() + streams_used, bytes, len);
    streams_used += len;
    return true;
  }

  // Builds fragment `index` from order[begin, end) into its slot.
  size_t build_fragment(const PredictionFrame& frame, int index, int begin, int end) {
    builder.Clear();
    const int count = end - begin;
    if (config.coding == PathCoding::kCurve) {
      size_t used = 0;
      for (int i = 0; i < count; ++i) {
        const int agent = order[static_cast<size_t>(begin + i)];
        const AgentPrediction& a = frame.agents[static_cast<size_t>(agent)];
        const size_t len = stream_size[static_cast<size_t>(agent)];
        curve::AgentRecord r{a.track_id,
                             static_cast<uint8_t>(a.type),
                             wire::to_cm(a.pose.position.x),
                             wire::to_cm(a.pose.position.y),
                             wire::to_bam(a.pose.heading_rad),
                             wire::to_cm_s(a.pose.speed_m_s),
                             {streams.data() + stream_offset[static_cast<size_t>(agent)], len}};
        used += curve::write_record(r, {records.data() + used, records.size() - used});
      }
      const auto offset = builder.CreateVector(records.data(), used);
      builder.Finish(build_header(frame, index, 0, offset), fb::PredictionIdentifier());
      return builder.GetSize();
    }
    std::array<flatbuffers::Offset<fb::Agent>, kMaxAgentsPerFragment> agents_small{};
    for (int i = 0; i < count; ++i) {
      const int agent = order[static_cast<size_t>(begin + i)];
      const int lvl = level[static_cast<size_t>(agent)];
      agents_small[static_cast<size_t>(i)] =
          build_agent(builder, frame.agents[static_cast<size_t>(agent)],
                      effective(kDetailLevels[static_cast<size_t>(lvl)]));
    }
    const auto agents = builder.CreateVector(agents_small.data(), static_cast<size_t>(count));
    const auto root = build_header(frame, index, agents, 0);
    builder.Finish(root, fb::PredictionIdentifier());
    return builder.GetSize();
  }

  // The fields in the order of the generated CreatePrediction; a Modes
  // fragment leaves out path_coding and agent_records, so it keeps the bytes
  // it had before they existed.
  flatbuffers::Offset<fb::Prediction> build_header(
      const PredictionFrame& frame, int index,
      flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<fb::Agent>>> agents,
      flatbuffers::Offset<flatbuffers::Vector<uint8_t>> agent_records) {
    std::array<fb::SignalGroup, io::kMaxSignalGroups> groups{};
    size_t n_groups = 0;
    bool stale = true;
    int32_t age_ms = -1;
    if (frame.signal != nullptr) {
      for (const io::SignalGroupState& g : frame.signal->groups) {
        if (g.group_id == 0) continue;
        groups[n_groups++] = fb::SignalGroup(
            g.group_id, static_cast<uint8_t>(g.event_state), static_cast<uint8_t>(g.color),
            static_cast<uint8_t>(g.movement), wire::to_ds(g.likely_end_s), wire::to_ds(g.min_end_s),
            wire::to_ds(g.max_end_s));
      }
      stale = frame.signal->controller_stale;
      age_ms = wire::to_age_ms(frame.signal->age_ns);
    }
    const auto groups_offset = builder.CreateVectorOfStructs(groups.data(), n_groups);
    const auto signal = fb::CreateSignal(builder, groups_offset, stale, age_ms);
    std::array<uint8_t, kMaxModes> scenes{};
    for (int k = 0; k < config.num_modes; ++k) {
      scenes[static_cast<size_t>(k)] =
          wire::to_unit_byte(frame.scene_probabilities[static_cast<size_t>(k)]);
    }
    const auto scenes_offset =
        builder.CreateVector(scenes.data(), static_cast<size_t>(config.num_modes));
    const bool curve = config.coding == PathCoding::kCurve;
    fb::PredictionBuilder b(builder);
    b.add_time_ms(frame.time_ms);
    if (curve) b.add_agent_records(agent_records);
    if (!curve) b.add_agents(agents);
    b.add_signal(signal);
    b.add_scene_probabilities(scenes_offset);
    b.add_cycle(frame.cycle);
    b.add_rsu_id(config.rsu_id);
    b.add_resolution_mm(static_cast<uint16_t>(resolution_mm));
    b.add_dt_ms(static_cast<uint16_t>(std::lround(config.dt_s * 1000.0f)));
    if (curve) b.add_path_coding(fb::PathCoding::Curve);
    b.add_horizon_steps(static_cast<uint8_t>(config.future_steps));
    b.add_fragment_count(kFragmentCountPlaceholder);
    b.add_fragment_index(static_cast<uint8_t>(index));
    return b.Finish();
  }

  DetailLevel effective(DetailLevel d) const {
    return {std::min(d.max_modes, config.num_modes), std::min(d.stride, config.future_steps)};
  }
};

PredictionEncoder::PredictionEncoder(const EncoderConfig& config)
    : impl_(std::make_unique<Impl>(config)) {}
PredictionEncoder::~PredictionEncoder() = default;

bool PredictionEncoder::ok() const { return impl_->ok; }
int PredictionEncoder::fragment_count() const { return impl_->fragment_count; }

std::span<const uint8_t> PredictionEncoder::fragment(int index) const {
  if (index < 0 || index >= impl_->fragment_count) return {};
  const size_t i = static_cast<size_t>(index);
  return {impl_->fragments.data() + i * impl_->config.mtu, impl_->fragment_sizes[i]};
}

EncodeError PredictionEncoder::encode(const PredictionFrame& frame, EncodeStats* stats) {
  Impl& s = *impl_;
  EncodeStats local;
  EncodeStats& st = stats != nullptr ? *stats : local;
  st = EncodeStats{};
  s.fragment_count = 0;
  s.streams_used = 0;
  s.scratch_owner = -1;
  if (!s.ok) return EncodeError::kBadConfig;
  if (frame.agents.size() > static_cast<size_t>(s.config.max_agents)) {
    return EncodeError::kTooManyAgents;
  }
  const auto n = static_cast<int>(frame.agents.size());

  // 1. Priority: nearest to a conflict zone first; track id breaks ties so the
  //    order is the same on every run.
  int n_valid = 0;
  for (int i = 0; i < n; ++i) {
    const AgentPrediction& a = frame.agents[static_cast<size_t>(i)];
    s.level[static_cast<size_t>(i)] = -1;
    if (!s.agent_valid(a)) {
      ++st.agents_invalid;
      continue;
    }
    // Thinned levels take longer steps; a fast agent may only fit the finer
    // ones (the levels' strides grow, so the feasible ones are a prefix).
    int feasible = -1;
    s.size_at_level[static_cast<size_t>(i)].fill(0);
    if (s.config.coding == PathCoding::kCurve) {
      // Any step fits; the coarsest level has the fewest bits (a level that
      // still does not encode is sized kUnsendable and never chosen). Its
      // size is kept for the reserve below.
      const size_t coarsest = kDetailLevels.size() - 1;
      const size_t size = s.agent_size(i, a, coarsest);
      const auto ai = static_cast<size_t>(i);
      s.coarsest_size[ai] = 0;
      if (size != kUnsendable) {
        feasible = static_cast<int>(coarsest);
        s.size_at_level[ai][coarsest] = size;
        if (s.curve_stream_size <= kCoarsestStreamCap) {
          std::memcpy(&s.coarsest_streams[ai * kCoarsestStreamCap], s.curve_bytes.data(),
                      s.curve_stream_size);
          s.coarsest_size[ai] = static_cast<uint8_t>(s.curve_stream_size);
        }
      }
    } else {
      while (feasible + 1 < static_cast<int>(kDetailLevels.size()) &&
             s.steps_fit(a, s.effective(kDetailLevels[static_cast<size_t>(feasible + 1)]))) {
        ++feasible;
      }
    }
    if (feasible < 0) {
      ++st.agents_invalid;  // a step longer than the coding can carry
      continue;
    }
    s.coarsest_level[static_cast<size_t>(i)] = static_cast<int8_t>(feasible);
    s.priority_distance[static_cast<size_t>(i)] = s.distance_to_conflict(a.pose.position);
    s.order[static_cast<size_t>(n_valid++)] = i;
  }
  std::sort(s.order.begin(), s.order.begin() + n_valid, [&](int l, int r) {
    const float dl = s.priority_distance[static_cast<size_t>(l)];
    const float dr = s.priority_distance[static_cast<size_t>(r)];
    if (dl != dr) return dl < dr;
    return frame.agents[static_cast<size_t>(l)].track_id <
           frame.agents[static_cast<size_t>(r)].track_id;
  });

  // 2. Sizes: every agent at the coarsest level (the reserve), the others
  //    only when the plan asks (0 = not built yet); and the header alone.
  const auto coarsest_of = [&](int agent) {
    return static_cast<size_t>(s.coarsest_level[static_cast<size_t>(agent)]);
  };
  const auto size_of = [&](int agent, size_t l) {
    size_t& size = s.size_at_level[static_cast<size_t>(agent)][l];
    if (size == 0) {
      size = s.agent_size(agent, frame.agents[static_cast<size_t>(agent)], l);
    }
    return size;
  };
  for (int p = 0; p < n_valid; ++p)
    size_of(s.order[static_cast<size_t>(p)], coarsest_of(s.order[static_cast<size_t>(p)]));
  const size_t header = s.build_fragment(frame, 0, 0, 0) + kPerFragmentSlack;
  const size_t mtu = s.config.mtu;
  // An agent too large for a fragment of its own at its coarsest level can
  // never be sent: invalid, so it does not drop the agents after it.
  {
    int kept = 0;
    for (int p = 0; p < n_valid; ++p) {
      const int agent = s.order[static_cast<size_t>(p)];
      if (s.size_at_level[static_cast<size_t>(agent)][coarsest_of(agent)] + header > mtu) {
        ++st.agents_invalid;
        continue;
      }
      s.order[static_cast<size_t>(kept++)] = agent;
    }
    n_valid = kept;
  }
  const size_t budget = s.config.cycle_byte_budget;
  s.reserve_after[static_cast<size_t>(n_valid)] = 0;
  for (int p = n_valid - 1; p >= 0; --p) {
    const int agent = s.order[static_cast<size_t>(p)];
    s.reserve_after[static_cast<size_t>(p)] =
        s.reserve_after[static_cast<size_t>(p + 1)] +
        s.size_at_level[static_cast<size_t>(agent)][coarsest_of(agent)];
  }

  // 3. Plan: walk agents in priority order and give each the richest level
  //    that still leaves room for every later agent at the coarsest level. A
  //    fragment closes when the next agent does not fit; its unused room is
  //    lost from the budget. An agent that fits nowhere, and all after it,
  //    are dropped (lowest priority first by construction).
  size_t spent = 0;      // bytes of closed fragments
  size_t open = header;  // bytes of the open fragment
  int sent = 0;
  s.fragment_begin[0] = 0;
  int fragments = 1;
  for (int p = 0; p < n_valid; ++p) {
    const int agent = s.order[static_cast<size_t>(p)];
    const size_t room_in_budget = budget > spent + open ? budget - spent - open : 0;
    int chosen = -1;
    for (size_t l = 0; l <= coarsest_of(agent); ++l) {
      // A finer level even its smallest possible size rules out is not built.
      const size_t least = s.size_at_least(l);
      if (l < coarsest_of(agent) &&
          (least + header > mtu ||
           least + s.reserve_after[static_cast<size_t>(p + 1)] > room_in_budget)) {
        continue;
      }
      const size_t size = size_of(agent, l);
      const bool fits_mtu = size + header <= mtu;
      const bool leaves_reserve =
          size + s.reserve_after[static_cast<size_t>(p + 1)] <= room_in_budget;
      if (fits_mtu && (leaves_reserve || l == coarsest_of(agent))) {
        chosen = static_cast<int>(l);
        break;
      }
    }
    if (chosen < 0) break;  // larger than a fragment even at the coarsest level
    const size_t size = size_of(agent, static_cast<size_t>(chosen));
    const int in_open = p - s.fragment_begin[static_cast<size_t>(fragments - 1)];
    if (open + size > mtu || in_open >= kMaxAgentsPerFragment) {
      if (fragments == kMaxFragments) break;
      spent += open;
      open = header;
      s.fragment_begin[static_cast<size_t>(fragments++)] = p;
    }
    if (spent + open + size > budget) break;
    open += size;
    if (s.config.coding == PathCoding::kCurve &&
        !s.keep_stream(agent, frame.agents[static_cast<size_t>(agent)],
                       static_cast<size_t>(chosen))) {
      return EncodeError::kFragmentOverflow;
    }
    s.level[static_cast<size_t>(agent)] = static_cast<int8_t>(chosen);
    ++st.agents_at_level[static_cast<size_t>(chosen)];
    ++sent;
  }
  // A fragment opened for an agent that then did not fit the budget is empty.
  if (fragments > 1 && s.fragment_begin[static_cast<size_t>(fragments - 1)] == sent) --fragments;
  s.fragment_begin[static_cast<size_t>(fragments)] = sent;
  st.agents_sent = sent;
  st.agents_dropped = n_valid - sent;

  // 4. Build every fragment into its slot, then patch in the count.
  for (int f = 0; f < fragments; ++f) {
    const size_t size = s.build_fragment(frame, f, s.fragment_begin[static_cast<size_t>(f)],
                                         s.fragment_begin[static_cast<size_t>(f + 1)]);
    // The sizes above are upper bounds, so this holds; the check keeps a
    // broken bound from ever putting an oversized datagram on the air.
    if (size > mtu) return EncodeError::kFragmentOverflow;
    std::memcpy(s.fragments.data() + static_cast<size_t>(f) * mtu, s.builder.GetBufferPointer(),
                size);
    s.fragment_sizes[static_cast<size_t>(f)] = size;
    st.bytes += size;
  }
  for (int f = 0; f < fragments; ++f) {
    fb::GetMutablePrediction(s.fragments.data() + static_cast<size_t>(f) * mtu)
        ->mutate_fragment_count(static_cast<uint8_t>(fragments));
  }
  s.fragment_count = fragments;
  st.fragments = fragments;
  return EncodeError::kOk;
}

}  // namespace i2x::payload
