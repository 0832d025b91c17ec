#include "test_frames.h"

#include <cmath>

namespace i2x::payload::testing {

io::SignalSnapshot example_signal() {
  io::SignalSnapshot s;
  s.time_ns = 1'000'000'000;
  s.controller_stale = false;
  s.age_ns = 40'000'000;
  const io::EventState states[] = {
      io::EventState::kStopAndRemain, io::EventState::kProtectedMovementAllowed,
      io::EventState::kPermissiveClearance, io::EventState::kPermissiveMovementAllowed};
  for (int g = 0; g < 4; ++g) {
    io::SignalGroupState& state = s.groups[static_cast<size_t>(g * 2)];
    state.group_id = static_cast<uint8_t>(g * 2 + 1);
    state.event_state = states[g];
    state.color = io::color_of(states[g]);
    state.movement = static_cast<io::Movement>(1 + g % 3);
    state.likely_end_s = 3.5f + static_cast<float>(g);
    state.min_end_s = 2.0f + static_cast<float>(g);
    state.max_end_s = g == 3 ? -1.0f : 20.0f;
  }
  return s;
}

std::vector<AgentPrediction> example_agents(int count, int modes, int steps, float dt_s,
                                            float first_distance_m, float spacing_m) {
  std::vector<AgentPrediction> agents(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i) {
    AgentPrediction& a = agents[static_cast<size_t>(i)];
    a.track_id = 1000 + static_cast<uint32_t>(i) * 7;
    a.type = i % 5 == 4 ? AgentType::kPedestrian : AgentType::kCar;
    const float bearing = 0.7f * static_cast<float>(i);
    const float r = first_distance_m + spacing_m * static_cast<float>(i);
    a.pose.position = {r * std::cos(bearing), r * std::sin(bearing)};
    a.pose.heading_rad = bearing + 3.14159f;  // driving towards the centre
    a.pose.speed_m_s = a.type == AgentType::kPedestrian ? 1.4f : 8.0f + static_cast<float>(i % 4);
    float total = 0.0f;
    for (int k = 0; k < modes; ++k) total += 1.0f / static_cast<float>(k + 1);
    for (int k = 0; k < modes; ++k) {
      ModePrediction& m = a.modes[static_cast<size_t>(k)];
      m.probability = 1.0f / static_cast<float>(k + 1) / total;
      const float yaw_rate = 0.1f * static_cast<float>(k) * (i % 2 == 0 ? 1.0f : -1.0f);
      Point p = a.pose.position;
      float heading = a.pose.heading_rad;
      for (int t = 0; t < steps; ++t) {
        heading += yaw_rate * dt_s;
        p.x += a.pose.speed_m_s * dt_s * std::cos(heading);
        p.y += a.pose.speed_m_s * dt_s * std::sin(heading);
        m.points[static_cast<size_t>(t)] = p;
      }
    }
  }
  return agents;
}

PredictionFrame example_frame(std::span<const AgentPrediction> agents,
                              const io::SignalSnapshot* signal, uint32_t cycle, int modes) {
  PredictionFrame f;
  f.rsu_id = 0;
  f.cycle = cycle;
  f.time_ms = 1'765'000'000'000ull + uint64_t{cycle} * 100;
  float total = 0.0f;
  for (int k = 0; k < modes; ++k) total += 1.0f / static_cast<float>(k + 1);
  for (int k = 0; k < modes; ++k) {
    f.scene_probabilities[static_cast<size_t>(k)] = 1.0f / static_cast<float>(k + 1) / total;
  }
  f.signal = signal;
  f.agents = agents;
  return f;
}

}  // namespace i2x::payload::testing
