"""Sizes and normalisation constants: the one place they are typed.

The exporter copies every value into the model card; the C++ side reads them
from there, never from here.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Sizes:
    n_max: int = 256  # agents per scene tensor (export); training pads per batch
    t_h: int = 20  # history steps up to and including "now"
    t_f: int = 50  # future steps predicted (5 s at 10 Hz)
    k: int = 6  # scene modes = maneuver intervals
    k_agents: int = 16  # nearest agents within radius_m
    k_lanes: int = 16  # nearest lane segments within lane_radius_m
    l_max: int = 16  # signal heads
    m_max: int = 512  # lane segments (static map)
    k_lane_lane: int = 8  # lane-graph neighbours per segment
    hidden: int = 64
    heads: int = 4
    iterations: int = 2  # spatial-temporal-mode attention rounds
    # Smooth decoder: each mode a Bernstein curve of this degree from the present state
    # (model.bernstein_basis); 0 = the T_f points directly (checkpoints before issue 16).
    basis_degree: int = 0
    # Lane graph: the first this many of the k_lane_lane slots are the segment's
    # predecessor, successor, left and right neighbour (4), the rest the nearest; 0 = nearest only.
    topology_slots: int = 0

    def replace(self, **changes) -> "Sizes":
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class Geometry:
    dt_s: float = 0.1
    radius_m: float = 30.0  # agent-agent neighbourhood
    lane_radius_m: float = 50.0  # agent-lane and lane-lane neighbourhood
    segment_length_m: float = 15.0  # lanes are cut into pieces at most this long
    dist_scale_m: float = 10.0  # edge distance feature = metres / dist_scale_m
    dt_scale_s: float = 1.0  # edge time feature = seconds / dt_scale_s
    speed_scale_mps: float = 10.0
    length_scale_m: float = 5.0
    width_scale_m: float = 2.0
    step_scale_m: float = 1.0  # per-step displacement feature scale
    still_speed_mps: float = 0.2  # below: velocity angle reads as 0 (cos 1, sin 0)
    still_step_m: float = 1e-3  # below: displacement angle reads as 0
    t_omega_s: float = 90.0  # the light PE's period scale T_Omega
    light_horizon_s: float = 90.0  # a colour not in the next three reads as this far
    mode_bound_cap_m: float = 100.0  # the open last interval's upper bound, for the query MLP
    mode_bound_scale_m: float = 10.0
    output_scale_m: float = 10.0  # decoder outputs are in units of this many metres


@dataclass(frozen=True)
class Switches:
    """Ablation switches of the paper: traffic lights, map, driving-strategy awareness."""

    csi: bool = True
    map: bool = True
    dsa: bool = True
    # Per-agent ordering of the strategy modes by the agent's own score before the
    # mode and spatial attention (I2XTraj Eq. 8-10): joint scene k pairs every
    # agent's k-th most likely strategy. False: slot k is maneuver interval k for all.
    sort_modes: bool = False


NUM_AGENT_TYPES = 6
NUM_MOVES = 5
AGENT_FEATURES = [
    ("speed", "m/s / speed_scale_mps"),
    ("cos_velocity_to_heading", "1"),
    ("sin_velocity_to_heading", "1"),
    ("length", "m / length_scale_m"),
    ("width", "m / width_scale_m"),
    ("type_car", "one-hot"),
    ("type_bus", "one-hot"),
    ("type_truck", "one-hot"),
    ("type_motorcycle", "one-hot"),
    ("type_bicycle", "one-hot"),
    ("type_pedestrian", "one-hot"),
    ("step_distance", "m / step_scale_m"),
    ("cos_step_to_heading", "1"),
    ("sin_step_to_heading", "1"),
]
EDGE_FEATURES = [
    ("distance", "m / dist_scale_m"),
    ("cos_bearing", "1 (bearing of the key in the query's frame)"),
    ("sin_bearing", "1"),
    ("cos_relative_heading", "1 (key heading minus query heading)"),
    ("sin_relative_heading", "1"),
    ("time_difference", "s / dt_scale_s (key time minus query time)"),
]
LANE_FEATURES = [
    ("length", "m / segment_length_m"),
    ("is_intersection", "0/1"),
    ("has_traffic_control", "0/1"),
    ("has_signal_head", "0/1 (a signal head controls this lane)"),
    ("turn_unknown", "one-hot"),
    ("turn_straight", "one-hot"),
    ("turn_left", "one-hot"),
    ("turn_right", "one-hot"),
    ("turn_uturn", "one-hot"),
]
LIGHT_TIME_FEATURES = [
    ("t_red", "s: -remaining if red now, else seconds until red begins"),
    ("t_green", "s: same for green"),
    ("t_yellow", "s: same for yellow"),
]
LIGHT_DIR_FEATURES = [(f"move_{n}", "one-hot") for n in ["unknown", "straight", "left", "right", "uturn"]]


def mode_bounds(diameter_m: float, k: int) -> list[tuple[float, float]]:
    """The K maneuver intervals on endpoint displacement: [0,1), [1, D/(K-2)), ..., [D, inf)."""
    if k < 3:
        raise ValueError("K must be at least 3 for the maneuver intervals")
    # D/(K-2) must exceed the 1 m of the standing interval for the edges to increase.
    d = max(float(diameter_m), 1.5 * (k - 2))
    edges = [0.0, 1.0] + [d * i / (k - 2) for i in range(1, k - 2)] + [d, math.inf]
    return [(edges[i], edges[i + 1]) for i in range(k)]
