// What the cycle asks of a predictor: K joint scene modes for the agents it
// names. The generated model and the constant-velocity fallback both sit
// behind this interface, so the cycle never knows which one ran.
#pragma once

#include <span>
#include <vector>

#include "i2x/io/signal_snapshot.h"
#include "i2x/payload/prediction_encoder.h"
#include "i2x/runtime/track_table.h"

namespace i2x::runtime {

struct PredictionRequest {
  const TrackTable* tracks = nullptr;
  // Agents to predict, each with at least one valid step in its history
  // window; out[i] is for slots[i].
  std::span<const int> slots;
  const io::SignalSnapshot* signals = nullptr;
};

class Predictor {
 public:
  virtual ~Predictor() = default;
  virtual const char* name() const = 0;
  virtual int num_modes() const = 0;
  virtual int future_steps() const = 0;
  // Fills, for each requested agent, modes[0..num_modes) (points and the
  // agent's probability of each mode), and scene_probabilities[0..num_modes).
  // Identity and pose are the cycle's job. Returns false when it cannot
  // predict this cycle; the cycle then falls back. Must not allocate.
  virtual bool predict(const PredictionRequest& request, std::span<payload::AgentPrediction> out,
                       std::span<float> scene_probabilities) = 0;

  // A predictor generated at several sizes (agent rows, ascending) can be held
  // to a smaller one when the board is too slow for the size the agents need
  // (DeadlineMonitor). Empty: one size.
  virtual std::span<const int> sizes() const { return {}; }
  // Later runs use at most sizes()[index] rows (the rest of the agents get a
  // fallback prediction); -1 lifts the hold.
  virtual void hold_to_size(int index) { (void)index; }
  // The index into sizes() of the last run; -1 when unknown.
  virtual int last_size() const { return -1; }
};

// One mode per agent: its newest motion continued at constant velocity.
class ConstantVelocityPredictor final : public Predictor {
 public:
  ConstantVelocityPredictor(int history_steps, int future_steps, float dt_s);
  const char* name() const override { return "constant-velocity"; }
  int num_modes() const override { return 1; }
  int future_steps() const override { return future_steps_; }
  bool predict(const PredictionRequest& request, std::span<payload::AgentPrediction> out,
               std::span<float> scene_probabilities) override;

 private:
  int future_steps_;
  float dt_s_;
  std::vector<TrackStep> steps_;
  std::vector<HistoryStep> motion_;
  std::vector<Vec2> future_;
};

}  // namespace i2x::runtime
