// The generated model behind the Predictor interface: the scene builder fills
// its inputs, the generated class runs, the outputs are decoded into the
// K joint scenes the encoder takes.
//
// GeneratedModelPredictor<Models...> is a template over generated classes
// (codegen's i2x_generate_model: static sizes, init(StaticInputs),
// run(Inputs, Outputs)). Several classes may be variants of one model that
// differ only in N_max (the same weights generated for N = 16, 64, ...,
// ascending): each cycle runs the smallest that holds the agents present now
// (choose_bucket). That works because the builder's per-agent tensors are
// row-major with the agent first and zero past the rows in use, so the first
// N rows of each are exactly variant N's input, and variant N's outputs are
// the first N rows of the largest one's.
//
// Memory: each generated object holds only its persistent part (what its
// init() computed from the map); init() and run() work in one scratch
// workspace of the largest variant's kScratchBytes, allocated once at
// start-up and handed to every variant (they never run at once). The float
// and the fixed-point model are two such predictors: a process constructs
// the one its numeric path selects, so it allocates that one's arena only
// (their weights are const data in the executable, paged in when read).
//
// Decoding: rows are the agents present now (sorted by track id). Modes are
// put in descending scene_probs order (the graph already sorts them; the
// order is re-checked, not assumed), so mode k of every agent is joint scene
// k; each agent keeps its own probability of each mode (agent_probs) and its
// traj_map points. An agent the cycle asks for that is not present now (a
// drop-out the table still carries) is no model row: it gets its
// constant-velocity continuation in every mode, probability 1/K, counted as
// agents_coasting. A cycle with no agent present declines (the cycle then
// sends the CV fallback and counts it).
#pragma once

#include <algorithm>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "i2x/runtime/model_binding.h"
#include "i2x/runtime/predictor.h"
#include "i2x/runtime/scene_builder.h"
#include "i2x/runtime/signal_heads.h"

namespace i2x::runtime {

// The index of the smallest of `sizes` (ascending) that holds `agents`; the
// largest when none does (the builder then cuts to it). -1 when empty.
int choose_bucket(std::span<const int> sizes, int agents);

inline constexpr int kMaxModelVariants = 8;

struct ModelPredictorCounters {
  uint64_t runs = 0;
  uint64_t declined_no_agents = 0;
  uint64_t agents_cut = 0;       // present beyond the largest variant's N
  uint64_t agents_coasting = 0;  // asked for but not present now
  uint64_t index_errors = 0;     // the generated code's own bounds checks
  // Fixed point only: input values the model's boundary saturated (NaN, inf,
  // beyond the calibrated range, a mask not 0 / 1); the cycle goes on.
  uint64_t saturated_inputs = 0;
  // Fixed point only: the same at init(), in the map's tensors (a map beyond
  // the calibrated ranges: counted once per init(), not per cycle).
  uint64_t saturated_map_inputs = 0;
  std::array<uint64_t, kMaxModelVariants> runs_per_variant{};
};

// Bytes for the generated models' scratch (their kScratchBytes), aligned;
// allocated once at start-up and not cleared: a generated call writes every
// scratch byte before it reads it.
class ScratchWorkspace {
 public:
  ScratchWorkspace(size_t bytes, size_t alignment);
  unsigned char* data() const { return bytes_.get(); }
  size_t size() const { return size_; }

 private:
  struct Release {
    size_t alignment;
    void operator()(unsigned char* p) const;
  };
  std::unique_ptr<unsigned char[], Release> bytes_;
  size_t size_;
};

// What every variant shares: the builder, the head states, output buffers
// sized for the largest variant, the decode.
class ModelPredictorCore {
 public:
  // `heads` may be null (no signal heads: every light slot masked).
  // `table_capacity` bounds the TrackTable slots a request may name.
  ModelPredictorCore(SceneBuilder* builder, SignalHeadStates* heads, int table_capacity,
                     int max_rows, int num_modes, int future_steps, float dt_s);

  // Builds this cycle's frame; returns the rows (0: nothing to run).
  int prepare(const PredictionRequest& request);
  // Decodes outputs of `rows` rows into `out` (request order).
  void decode(const PredictionRequest& request, std::span<payload::AgentPrediction> out,
              std::span<float> scene_probabilities);

  // Per-head lights from elsewhere (a recording's light table, the golden
  // scenes) instead of the snapshots, while set; the span must outlive use.
  void set_fixed_lights(std::span<const HeadLight> lights) {
    fixed_lights_ = lights;
    use_fixed_lights_ = true;
  }

  SceneBuilder& builder() { return *builder_; }
  const SceneBuilder& builder() const { return *builder_; }
  const FrameStats& last_frame() const { return frame_; }
  const ModelPredictorCounters& counters() const { return counters_; }
  // Raw outputs of the last run (largest variant's layout).
  std::span<const float> traj_map() const { return traj_map_; }
  std::span<const float> agent_probs() const { return agent_probs_; }
  std::span<const float> scene_probs() const { return scene_probs_; }
  int last_variant() const { return last_variant_; }
  // Rows at most from now on (the deadline monitor's hold; the builder cuts to it).
  void hold_rows(int rows) { row_hold_ = rows; }

 protected:
  SceneBuilder* builder_;
  SignalHeadStates* heads_;
  int max_rows_, k_, t_f_;
  int row_hold_ = -1;  // -1: none
  float dt_s_;
  FrameStats frame_;
  ModelPredictorCounters counters_;
  std::vector<float> traj_map_, traj_local_, agent_probs_, scene_probs_;
  std::vector<int64_t> mode_order_;
  std::vector<int> request_index_of_slot_;
  std::vector<TrackStep> steps_;
  std::vector<HistoryStep> motion_;
  std::vector<Vec2> future_;
  int last_variant_ = -1;
  std::span<const HeadLight> fixed_lights_;
  bool use_fixed_lights_ = false;
};

// A generated fixed-point class: its boundary counts the inputs it saturated.
template <class M>
concept CountsSaturatedInputs = requires(const M& m) {
  m.saturated_inputs();
};

template <class... Models>
class GeneratedModelPredictor final : public Predictor, public ModelPredictorCore {
  static_assert(sizeof...(Models) >= 1 && sizeof...(Models) <= kMaxModelVariants);
  using Largest = std::tuple_element_t<sizeof...(Models) - 1, std::tuple<Models...>>;
  static constexpr int kSizes[] = {static_cast<int>(Models::kN_max)...};
  static_assert(std::is_sorted(std::begin(kSizes), std::end(kSizes)),
                "variants ascending in N_max");

 public:
  // The largest variant's agents: the scene builder's rows (make_model_predictor).
  static constexpr int kLargestN = static_cast<int>(Largest::kN_max);
  // One scratch workspace serves every variant.
  static constexpr size_t kScratchBytes = std::max({size_t{1}, Models::kScratchBytes...});
  static constexpr size_t kScratchAlignment = std::max({Models::kScratchAlignment...});
  static constexpr size_t kPersistentBytes = (Models::kPersistentBytes + ...);
  // The fixed-point model's classes count saturated inputs; the float ones do not.
  static constexpr bool kFixedPoint = (CountsSaturatedInputs<Models> && ...);
  GeneratedModelPredictor(SceneBuilder* builder, SignalHeadStates* heads, int table_capacity,
                          float dt_s)
      : ModelPredictorCore(
            builder, heads, table_capacity,
            std::min<int>(static_cast<int>(Largest::kN_max), builder->card().sizes.n_max),
            static_cast<int>(Largest::kK), static_cast<int>(Largest::kT_f), dt_s),
        scratch_(kScratchBytes, kScratchAlignment),
        models_(std::make_unique<Models>()...) {}

  // The card the builder read must be the one the classes were generated
  // from (every size but N_max); then the map stage's tensors go to init().
  bool init(std::string* error) {
    bool ok = true;
    std::apply([&](auto&... m) { ((ok = ok && init_one(*m, error)), ...); }, models_);
    return ok;
  }

  const char* name() const override {
    return kFixedPoint ? "i2xtraj-rt (generated, fixed point)" : "i2xtraj-rt (generated)";
  }
  int num_modes() const override { return k_; }
  int future_steps() const override { return t_f_; }
  std::span<const int> variant_sizes() const { return kSizes; }
  std::span<const int> sizes() const override { return kSizes; }
  void hold_to_size(int index) override {
    hold_rows(index >= 0 && index < static_cast<int>(std::size(kSizes))
                  ? kSizes[static_cast<size_t>(index)]
                  : -1);
  }
  int last_size() const override { return last_variant_; }
  const ScratchWorkspace& scratch() const { return scratch_; }

  bool predict(const PredictionRequest& request, std::span<payload::AgentPrediction> out,
               std::span<float> scene_probabilities) override {
    const int rows = prepare(request);
    if (rows == 0) return false;
    const int v = choose_bucket(kSizes, rows);
    last_variant_ = v;
    run_variant(v, std::index_sequence_for<Models...>{});
    ++counters_.runs;
    ++counters_.runs_per_variant[static_cast<size_t>(v)];
    decode(request, out, scene_probabilities);
    return true;
  }

 private:
  template <class M>
  bool init_one(M& m, std::string* error) {
    const SceneSizes& s = builder_->card().sizes;
    if (M::kT_h != s.t_h || M::kT_f != s.t_f || M::kK != s.k || M::kk_agents != s.k_agents ||
        M::kk_lanes != s.k_lanes || M::kL_max != s.l_max || M::klanes_count != s.lanes_count ||
        M::kk_lane_lane != s.k_lane_lane || M::kagent_features != s.agent_features ||
        M::kedge_features != s.edge_features || M::klane_features != s.lane_features ||
        M::kN_max > s.n_max) {
      *error = "the generated model's sizes differ from the model card " + builder_->card().name;
      return false;
    }
    init_static(m);
    return true;
  }

  // The map stage: the builder's static tensors through m's init().
  template <class M>
  void init_static(M& m) {
    int64_t saturated_before = 0;
    if constexpr (kFixedPoint) saturated_before = m.saturated_inputs();
    m.init(bind_map_inputs<M>(*builder_), scratch_.data());
    if constexpr (kFixedPoint)
      counters_.saturated_map_inputs +=
          static_cast<uint64_t>(m.saturated_inputs() - saturated_before);
  }

  template <size_t... I>
  void run_variant(int v, std::index_sequence<I...>) {
    ((static_cast<int>(I) == v ? run_one(*std::get<I>(models_)) : void()), ...);
  }

  template <class M>
  void run_one(M& m) {
    const typename M::Inputs in = bind_cycle_inputs<M>(*builder_);
    const typename M::Outputs o{.traj_map = traj_map_.data(),
                                .traj_local = traj_local_.data(),
                                .agent_probs = agent_probs_.data(),
                                .scene_probs = scene_probs_.data(),
                                .mode_order = mode_order_.data()};
    const int64_t errors_before = m.index_errors();
    if constexpr (kFixedPoint) {
      const int64_t saturated_before = m.saturated_inputs();
      m.run(in, o, scratch_.data());
      counters_.saturated_inputs += static_cast<uint64_t>(m.saturated_inputs() - saturated_before);
    } else {
      m.run(in, o, scratch_.data());
    }
    counters_.index_errors += static_cast<uint64_t>(m.index_errors() - errors_before);
  }

  ScratchWorkspace scratch_;
  std::tuple<std::unique_ptr<Models>...> models_;
};

// The generated model's start-up, in one place: from a model card, the
// intersection's map and its signal heads (an empty table: every light slot
// masked), the scene builder and its map stage, the head states (the card's
// light horizon), the predictor over a TrackTable of `table_capacity` slots at
// the card's dt, and its init. Start-up only (it allocates); the predictor's
// cycle then does not. The parts own what the predictor points at.
template <class P>
struct ModelPredictorParts {
  std::unique_ptr<SceneBuilder> builder;
  std::unique_ptr<SignalHeadStates> heads;
  std::unique_ptr<P> predictor;
};

// P is a GeneratedModelPredictor<...>. False with `error` when the card's
// sizes cannot hold the map or the generated classes differ from the card;
// `out` is then left as it was.
template <class P>
bool make_model_predictor(const ModelCard& card, const SceneMap& map, const SignalHeadTable& heads,
                          int table_capacity, ModelPredictorParts<P>* out, std::string* error) {
  ModelPredictorParts<P> parts;
  // The builder holds the largest generated size's rows, which a board
  // profile may set above or below the card's own N_max (--dim N_max=...).
  ModelCard sized = card;
  sized.sizes.n_max = P::kLargestN;
  parts.builder = std::make_unique<SceneBuilder>(sized);
  if (!parts.builder->build_map(map, heads.heads, error)) return false;
  parts.heads =
      std::make_unique<SignalHeadStates>(heads, static_cast<float>(card.constants.light_horizon_s));
  parts.predictor = std::make_unique<P>(parts.builder.get(), parts.heads.get(), table_capacity,
                                        static_cast<float>(card.constants.dt_s));
  if (!parts.predictor->init(error)) return false;
  *out = std::move(parts);
  return true;
}

}  // namespace i2x::runtime
