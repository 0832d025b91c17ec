// Prediction frames for the payload tests: smooth, deterministic paths with
// the shapes of turning and straight traffic, and a signal snapshot.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "i2x/io/signal_snapshot.h"
#include "i2x/payload/prediction_encoder.h"

namespace i2x::payload::testing {

io::SignalSnapshot example_signal();

// Agent i starts at distance first_distance_m + i * spacing_m from the origin
// and has `modes` futures of `steps` points (mode k turns by k * 0.1 rad/s).
std::vector<AgentPrediction> example_agents(int count, int modes, int steps, float dt_s,
                                            float first_distance_m = 5.0f, float spacing_m = 3.0f);

PredictionFrame example_frame(std::span<const AgentPrediction> agents,
                              const io::SignalSnapshot* signal, uint32_t cycle, int modes);

}  // namespace i2x::payload::testing
