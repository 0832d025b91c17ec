"""The one in-memory scene type every loader produces and the model consumes.

Contract (sim owns this file; fields may be added, meanings never change):
- time runs along axis T at a fixed step `dt` (0.1 s for 10 Hz); `timestamps[t]`
  is in seconds;
- agents run along axis N; an agent absent at a step has valid[n, t] = False and
  its state values there are meaningless (never read them);
- positions in metres in the intersection's map frame, headings in radians
  (counter-clockwise from +x), velocities in m/s;
- signal heads run along axis L, one per (stop line, direction) as in the
  V2X-Seq traffic-light CSV; colours use LIGHT_* codes;
- what a real recording does not tell is marked, never guessed: a light position
  of NaN (unknown), a remaining time of -1 with colour LIGHT_UNKNOWN, an agent
  length/width of 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

# Agent types (V2X-Seq `type` column names in brackets).
AGENT_CAR, AGENT_BUS, AGENT_TRUCK, AGENT_MOTORCYCLE, AGENT_BICYCLE, AGENT_PEDESTRIAN = range(6)
AGENT_TYPE_NAMES = ["VEHICLE", "BUS", "TRUCK", "MOTORCYCLIST", "BICYCLE", "PEDESTRIAN"]

# Light colours as the V2X-Seq CSV names them.
LIGHT_UNKNOWN, LIGHT_RED, LIGHT_YELLOW, LIGHT_GREEN = range(4)
LIGHT_COLOR_NAMES = ["UNKNOWN", "RED", "YELLOW", "GREEN"]

# Movement (turn direction) codes shared by lanes and lights; same numbers as the
# DBC's `movement` signal (io/signal_controller.dbc).
MOVE_UNKNOWN, MOVE_STRAIGHT, MOVE_LEFT, MOVE_RIGHT, MOVE_UTURN = range(5)
MOVE_NAMES = ["UNKNOWN", "STRAIGHT", "LEFT", "RIGHT", "UTURN"]
# Signal heads for crossings (real data, e.g. SinD's pedestrian lights); DBC numbers too.
# Kept out of MOVE_NAMES, whose five entries lanes and vehicle heads use.
MOVE_PEDESTRIAN, MOVE_BICYCLE = 5, 6
SIGNAL_MOVE_NAMES = MOVE_NAMES + ["PEDESTRIAN", "BICYCLE"]

# Columns of Scene.states.
STATE_X, STATE_Y, STATE_HEADING, STATE_VX, STATE_VY, STATE_LENGTH, STATE_WIDTH = range(7)
STATE_DIM = 7


@dataclass
class Lane:
    lane_id: str
    centerline: np.ndarray  # [P, 2] metres, sampled at 1 m or finer, in driving order
    turn_direction: int = MOVE_UNKNOWN
    is_intersection: bool = False
    has_traffic_control: bool = False
    predecessors: List[str] = field(default_factory=list)
    successors: List[str] = field(default_factory=list)
    l_neighbor_id: Optional[str] = None
    r_neighbor_id: Optional[str] = None
    signal_group: Optional[int] = None  # controlling group for intersection connectors
    lane_type: Optional[str] = None  # VEHICLE or BIKE (Argoverse 2's names); None: not said


@dataclass
class MapData:
    lanes: Dict[str, Lane]
    center: np.ndarray  # [2] intersection centre
    diameter: float  # intersection diameter D (metres) for the maneuver intervals


@dataclass
class Scene:
    scene_id: str
    intersection_id: str
    geometry: str  # "large", "medium", "small", "t_junction", "skewed", or a dataset name
    dt: float
    timestamps: np.ndarray  # [T] seconds
    agent_ids: np.ndarray  # [N] int64 track ids
    agent_types: np.ndarray  # [N] int8, AGENT_*
    states: np.ndarray  # [N, T, STATE_DIM] float32
    valid: np.ndarray  # [N, T] bool
    light_positions: np.ndarray  # [L, 2] stop-line positions
    light_directions: np.ndarray  # [L] int8, MOVE_*
    light_lane_ids: List[str]  # [L] the lane each head controls
    light_colors: np.ndarray  # [T, L, 3] int8: current colour and the next two (LIGHT_*)
    light_remaining: np.ndarray  # [T, L, 3] float32 seconds each of those colours lasts (first: remaining)
    map: Optional[MapData] = None
    history_steps: int = 50  # steps up to and including "now" (index history_steps - 1)
    future_steps: int = 50
    # Length unit of positions, sizes and speeds: "m", or "px" for image-space data
    # (VTP-TL) whose metric scale is unknown.
    units: str = "m"
    # [N, T, 2] the recording's own velocity where the states carry causal
    # differences instead (real recordings whose velocities are smoothed over
    # future frames); None: the states' velocity is the recording's.
    recorded_velocity: Optional[np.ndarray] = None

    @property
    def num_agents(self) -> int:
        return int(self.agent_ids.shape[0])

    @property
    def num_steps(self) -> int:
        return int(self.timestamps.shape[0])

    def validate(self) -> None:
        """Raises ValueError naming the scene and the inconsistent field."""
        n, t = self.num_agents, self.num_steps
        checks = [
            (self.agent_types.shape == (n,), "agent_types"),
            (self.states.shape == (n, t, STATE_DIM), "states"),
            (self.valid.shape == (n, t), "valid"),
            (self.light_colors.shape[:1] == (t,) and self.light_colors.shape[2:] == (3,), "light_colors"),
            (self.light_remaining.shape == self.light_colors.shape, "light_remaining"),
            (self.light_positions.shape == (self.light_colors.shape[1], 2), "light_positions"),
            (len(np.unique(self.agent_ids)) == n, "agent_ids (duplicates)"),
            (self.recorded_velocity is None or self.recorded_velocity.shape == (n, t, 2), "recorded_velocity"),
        ]
        for ok, name in checks:
            if not ok:
                raise ValueError(f"scene {self.scene_id}: bad {name}")
        if not np.all(np.isfinite(self.states[self.valid])):
            raise ValueError(f"scene {self.scene_id}: non-finite state in a valid step")
