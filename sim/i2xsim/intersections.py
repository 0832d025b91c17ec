"""The five intersection geometries and their signal plans, as plain data.

An intersection is a centre node with arms. Each arm has an incoming edge (lanes
listed from the kerb outwards, each lane naming the movements it allows: S, L, R,
U) and an outgoing edge. Movements are classified from the arm angles, so the
same code serves orthogonal, skewed and three-arm junctions.

A signal plan is a list of stages; each stage names the signal groups that are
green in it ('G' protected, 'g' permissive, i.e. yield to conflicting traffic)
and how long. Groups are keyed (arm index, kind), kinds S (through), L (left and
U-turn), R (right), P (the crosswalk over that arm), B (the arm's bicycle lane:
straight on and right).

Sites with `bypass_right` turn right on a slip road: the kerb lane leaves the
approach SPLIT_M before the centre, runs behind a channelising island and merges
(yielding) into the exit MERGE_M after it; pedestrians cross it on a zebra at the
split. Sites with `bike_lanes` have a bicycle lane beside the kerb on every road.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, List, Tuple

import numpy as np

from .scene import MOVE_LEFT, MOVE_RIGHT, MOVE_STRAIGHT, MOVE_UTURN

GEOMETRIES = ["large", "medium", "small", "t_junction", "skewed"]

YELLOW_S = 3.0
ALL_RED_S = 2.0

GROUP_KINDS = "SLRP"
MOVEMENT_OF_LETTER = {"S": MOVE_STRAIGHT, "L": MOVE_LEFT, "R": MOVE_RIGHT, "U": MOVE_UTURN}
# The group kind that controls a movement: U-turns go with the left arrow.
KIND_OF_LETTER = {"S": "S", "L": "L", "U": "L", "R": "R"}

GroupKey = Tuple[int, str]
# Bicycle groups come after the four kinds of up to four arms (17..20), so adding
# bicycle lanes to a site leaves the numbers of its other groups alone.
BIKE_GROUP_BASE = 16

BIKE_LANE_WIDTH_M = 1.5
SPLIT_M = 60.0  # where a slip road leaves its approach (the split node), from the centre
MERGE_M = 65.0  # where it joins the exit (the merge node)
# The slip road continues its kerb lane and tapers out to the island over the
# first metres, and back in over the last ones onto the exit's kerb lane (over
# the exit's bicycle lane, whose cyclists it yields to).
SPLIT_TAPER_M = 12.0
MERGE_TAPER_M = 20.0
ISLAND_M = 2.0  # the channelising island between the slip road and the main lanes
SLIP_RADIUS_M = 20.0


def group_id(key: GroupKey) -> int:
    """CAN signal-group id (1..32) of a group key."""
    arm, kind = key
    if kind == "B":
        return BIKE_GROUP_BASE + arm + 1
    return arm * len(GROUP_KINDS) + GROUP_KINDS.index(kind) + 1


@dataclass
class Arm:
    name: str
    angle_deg: float  # direction from the centre outwards, counter-clockwise from +x
    in_lanes: List[str]  # movements per lane at the stop line, kerb first, e.g. ["SR", "S", "LU"]
    out_lanes: int
    length_m: float = 150.0


@dataclass
class Stage:
    green: Dict[GroupKey, str]  # group -> 'G' or 'g'
    weight: float  # share of the cycle's green time
    min_green_s: float = 8.0


@dataclass
class Intersection:
    intersection_id: str
    geometry: str
    arms: List[Arm]
    lane_width_m: float
    speed_mps: float
    stages: List[Stage]
    cycle_s: float
    offset_s: float = 0.0
    # Right turns bypass the signal on a slip road (a kerb lane upstream of the
    # split, not counted in in_lanes).
    bypass_right: bool = False
    pedestrians: bool = True
    bike_lanes: bool = False
    extra: Dict[str, float] = field(default_factory=dict)

    def turn(self, from_arm: int, to_arm: int) -> str:
        """Movement letter for driving in on from_arm and out on to_arm."""
        if from_arm == to_arm:
            return "U"
        heading_in = self.arms[from_arm].angle_deg + 180.0
        delta = (self.arms[to_arm].angle_deg - heading_in + 180.0) % 360.0 - 180.0
        if abs(delta) < 35.0:
            return "S"
        return "L" if delta > 0 else "R"

    def targets(self, from_arm: int, letter: str) -> List[int]:
        return [j for j in range(len(self.arms)) if self.turn(from_arm, j) == letter]


def right_target(inter: Intersection, arm: int):
    targets = inter.targets(arm, "R")
    return targets[0] if targets else None


def has_slip(inter: Intersection, arm: int) -> bool:
    return inter.bypass_right and right_target(inter, arm) is not None


def movements(inter: Intersection, arm: int) -> str:
    """Movement letters drivers can make from an arm (slip road included)."""
    lanes = "".join(inter.arms[arm].in_lanes) + ("R" if has_slip(inter, arm) else "")
    return "".join(m for m in "SLRU" if m in lanes)


def _with_bike_groups(stages: List[Stage], n_arms: int) -> List[Stage]:
    """Each arm's bicycle group is green while its vehicles go straight (or, with
    no through movement, turn), permissive: cyclists yield to protected turns
    and to pedestrians."""
    for stage in stages:
        for a in range(n_arms):
            through = stage.green.get((a, "S"))
            turning = any(k[0] == a and k[1] in "LR" for k in stage.green)
            no_through = not any(k == (a, "S") for st in stages for k in st.green)
            if through or (no_through and turning):
                stage.green[(a, "B")] = "g"
    return stages


def green_durations(inter: Intersection) -> List[float]:
    """Green time per stage so the whole cycle (with clearances) lasts cycle_s."""
    clearance = sum(clearance_after(inter, i) for i in range(len(inter.stages)))
    free = inter.cycle_s - clearance - sum(s.min_green_s for s in inter.stages)
    if free < 0:
        raise ValueError(f"{inter.intersection_id}: cycle {inter.cycle_s} s too short")
    total_weight = sum(s.weight for s in inter.stages)
    greens = [s.min_green_s + free * s.weight / total_weight for s in inter.stages]
    # Whole seconds keep phase ends on the 10 Hz grid; the rounding error goes to stage 0.
    rounded = [float(round(g)) for g in greens]
    rounded[0] += inter.cycle_s - clearance - sum(rounded)
    return rounded


def ending_groups(inter: Intersection, i: int) -> List[GroupKey]:
    nxt = inter.stages[(i + 1) % len(inter.stages)]
    return [g for g in inter.stages[i].green if g not in nxt.green]


def clearance_after(inter: Intersection, i: int) -> float:
    return YELLOW_S + ALL_RED_S if ending_groups(inter, i) else 0.0


def _four_arm_stages(protected_left: bool, permissive_left: bool, with_peds: bool,
                     right_in_stage: bool = True) -> List[Stage]:
    stages = []
    for road, cross in (((0, 2), (1, 3)), ((1, 3), (0, 2))):
        if protected_left:
            stages.append(Stage({(a, "L"): "G" for a in road}, weight=1.0, min_green_s=7.0))
        through: Dict[GroupKey, str] = {}
        for a in road:
            through[(a, "S")] = "G"
            if right_in_stage:
                through[(a, "R")] = "g"
            if permissive_left:
                through[(a, "L")] = "g"
        if with_peds:
            for a in cross:
                through[(a, "P")] = "G"
        stages.append(Stage(through, weight=3.0, min_green_s=10.0))
    return stages


def _t_stages(with_peds: bool) -> List[Stage]:
    # Arms: 0 east, 1 west (the main road), 2 the stem.
    return [
        Stage({(0, "S"): "G", (1, "S"): "G", (1, "R"): "g", (0, "L"): "g",
               **({(2, "P"): "G"} if with_peds else {})}, weight=3.0, min_green_s=10.0),
        Stage({(0, "S"): "G", (0, "L"): "G"}, weight=1.0, min_green_s=7.0),
        Stage({(2, "L"): "G", (2, "R"): "G",
               **({(0, "P"): "G", (1, "P"): "G"} if with_peds else {})}, weight=2.0,
              min_green_s=10.0),
    ]


def make_intersection(geometry: str, variant: int, seed: int) -> Intersection:
    """Intersection `variant` of a geometry; lane widths, angles, speeds and the
    cycle vary with (seed, geometry, variant), so each variant is its own site."""
    rng = np.random.default_rng([seed, GEOMETRIES.index(geometry), variant])
    iid = f"{geometry}_{variant}"
    cycle = float(rng.integers(60, 151))
    offset = float(rng.integers(0, int(cycle)))
    if geometry == "large":
        # The right-turn lane leaves for the slip road before the stop line.
        lanes = ["S", "S", "S", "L", "LU"]
        arms = [Arm(n, a, list(lanes), 4) for n, a in zip("ENWS", (0, 90, 180, 270))]
        cycle = float(rng.integers(110, 151))
        inter = Intersection(iid, geometry, arms, round(float(rng.uniform(3.3, 3.6)), 2),
                             round(float(rng.uniform(15.0, 17.0)), 1),
                             _with_bike_groups(_four_arm_stages(True, False, True,
                                                                right_in_stage=False), 4),
                             cycle, offset % cycle, bypass_right=True, bike_lanes=True)
    elif geometry == "medium":
        lanes = ["SR", "S", "LU"]
        arms = [Arm(n, a, list(lanes), 2) for n, a in zip("ENWS", (0, 90, 180, 270))]
        cycle = float(rng.integers(80, 131))
        # Some medium sites have bicycle lanes; at the first one cyclists ride in
        # the kerb lane (and its recordings, the replay demo's included, stay as they were).
        bikes = variant >= 1
        stages = _four_arm_stages(True, True, True)
        inter = Intersection(iid, geometry, arms, round(float(rng.uniform(3.1, 3.4)), 2),
                             round(float(rng.uniform(12.5, 14.5)), 1),
                             _with_bike_groups(stages, 4) if bikes else stages, cycle,
                             offset % cycle, bike_lanes=bikes)
    elif geometry == "small":
        arms = [Arm(n, a, ["LSR"], 1) for n, a in zip("ENWS", (0, 90, 180, 270))]
        cycle = float(rng.integers(60, 91))
        inter = Intersection(iid, geometry, arms, round(float(rng.uniform(2.9, 3.1)), 2),
                             round(float(rng.uniform(9.0, 11.5)), 1),
                             _four_arm_stages(False, True, True), cycle, offset % cycle)
    elif geometry == "t_junction":
        arms = [Arm("E", 0, ["S", "LU"], 2), Arm("W", 180, ["SR", "S"], 2),
                Arm("S", 270, ["R", "L"], 2)]
        cycle = float(rng.integers(70, 121))
        inter = Intersection(iid, geometry, arms, round(float(rng.uniform(3.1, 3.4)), 2),
                             round(float(rng.uniform(12.5, 14.5)), 1),
                             _with_bike_groups(_t_stages(True), 3), cycle, offset % cycle,
                             bike_lanes=True)
    elif geometry == "skewed":
        skew = float(rng.uniform(55.0, 70.0))
        arms = [Arm("E", 0, ["SR", "LU"], 2), Arm("NE", skew, ["SR", "L"], 2),
                Arm("W", 180, ["SR", "LU"], 2), Arm("SW", 180 + skew, ["SR", "L"], 2)]
        cycle = float(rng.integers(80, 141))
        inter = Intersection(iid, geometry, arms, round(float(rng.uniform(3.2, 3.5)), 2),
                             round(float(rng.uniform(12.5, 14.5)), 1),
                             _with_bike_groups(_four_arm_stages(True, True, True), 4), cycle,
                             offset % cycle, bike_lanes=True, extra={"skew_deg": skew})
    else:
        raise ValueError(f"unknown geometry {geometry!r}; known: {GEOMETRIES}")
    green_durations(inter)  # fails early on an impossible cycle
    return inter


def arm_point(arm: Arm, distance: float) -> Tuple[float, float]:
    a = math.radians(arm.angle_deg)
    return distance * math.cos(a), distance * math.sin(a)
