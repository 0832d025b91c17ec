// A generated I2XTraj-RT class's input structs (StaticInputs for init(),
// Inputs for run(); float or fixed point, any N_max: the same fields) bound
// to a source of scene tensors, in one place: any object whose accessors
// lane_attr(), ..., agent_pose() give each tensor's first element (the
// SceneBuilder; the golden tests' scenes, i2x/testing/golden_scene.h).
// Header-only and dependency-free, so test support and benchmarks bind the
// same way without the runtime library.
#pragma once

namespace i2x::runtime {

// The map stage's tensors (static: init() reads them once).
template <class M, class Source>
typename M::StaticInputs bind_map_inputs(const Source& s) {
  return {.lane_attr = s.lane_attr(),
          .lane_nbr_index = s.lane_nbr_index(),
          .lane_nbr_edge = s.lane_nbr_edge(),
          .lane_nbr_mask = s.lane_nbr_mask(),
          .light_dir = s.light_dir(),
          .mode_bounds = s.mode_bounds()};
}

// One cycle's tensors (run() reads them).
template <class M, class Source>
typename M::Inputs bind_cycle_inputs(const Source& s) {
  return {.agent_feat = s.agent_feat(),
          .agent_mask = s.agent_mask(),
          .hist_edge = s.hist_edge(),
          .agent_nbr_index = s.agent_nbr_index(),
          .agent_nbr_edge = s.agent_nbr_edge(),
          .agent_nbr_mask = s.agent_nbr_mask(),
          .lane_index = s.lane_index(),
          .lane_edge = s.lane_edge(),
          .lane_edge_mask = s.lane_edge_mask(),
          .light_edge = s.light_edge(),
          .light_time = s.light_time(),
          .light_mask = s.light_mask(),
          .agent_pose = s.agent_pose()};
}

}  // namespace i2x::runtime
