"""Runs one SUMO recording of an intersection and returns it in memory: the
full-length Scene (tracks, lights, map), the signal schedule and the extra map
facts. Writing files is recording.py's job."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Set, Tuple

import numpy as np

from . import network
from .intersections import Intersection, has_slip, movements
from .scene import (AGENT_BICYCLE, AGENT_BUS, AGENT_CAR, AGENT_MOTORCYCLE, AGENT_PEDESTRIAN,
                    AGENT_TRUCK, LIGHT_UNKNOWN, STATE_DIM, MapData, Scene)
from .signals import SignalSchedule

import libsumo  # noqa: E402  (network.py put SUMO's tools on the path)

DT = 0.1

# Real dimensions (length, width, height in metres), SUMO class, max speed, share of traffic.
VEHICLE_TYPES = {
    "car": (AGENT_CAR, 4.6, 1.85, 1.5, "passenger", 16.7, 0.80),
    "bus": (AGENT_BUS, 12.0, 2.55, 3.2, "bus", 13.9, 0.04),
    "truck": (AGENT_TRUCK, 9.0, 2.5, 3.5, "truck", 13.9, 0.06),
    "motorcycle": (AGENT_MOTORCYCLE, 2.1, 0.8, 1.5, "motorcycle", 16.7, 0.06),
    "bicycle": (AGENT_BICYCLE, 1.8, 0.65, 1.7, "bicycle", 5.5, 0.04),
}
PEDESTRIAN_SIZE = (0.5, 0.5, 1.7)

# Vehicles per hour per incoming lane, and pedestrians per hour per arm.
DEMAND = {"sparse": (90, 30), "medium": (300, 80), "peak": (650, 150)}
TURN_SHARE = {"S": 0.6, "L": 0.2, "R": 0.15, "U": 0.05}


@dataclass
class Recording:
    scene: Scene
    inter: Intersection
    schedule: SignalSchedule
    map_extra: dict
    heads: List[dict]
    demand: str
    seed: int
    start_epoch: float
    first_tenths: int  # simulation time of the scene's first step, in 0.1 s
    teleports: int = 0  # SUMO's way out of gridlock; each one ends a track and starts a new one
    # SUMO vehicle id -> (type, lanes it drove on, internal lanes included); not written.
    lanes_used: Dict[str, Tuple[str, Set[str]]] = field(default_factory=dict)


def _vtype(name: str, extra: str = "") -> str:
    _, length, width, _, vclass, vmax, _ = VEHICLE_TYPES[name]
    return (f'<vType id="{name}" vClass="{vclass}" length="{length}" width="{width}" '
            f'maxSpeed="{vmax}" minGap="2.0" sigma="0.5" speedFactor="normc(1,0.1,0.7,1.3)"{extra}/>')


def write_routes(inter: Intersection, demand: str, duration_s: float, path: Path) -> None:
    veh_rate, ped_rate = DEMAND[demand]
    lines = ["<routes>", '  <vTypeDistribution id="mix">']
    for name, info in VEHICLE_TYPES.items():
        if name == "bicycle" and inter.bike_lanes:
            continue  # cyclists get their own flows, on the bicycle lanes
        share = f' probability="{info[6]}"'
        lines.append("    " + _vtype(name, share))
    lines.append("  </vTypeDistribution>")
    if inter.bike_lanes:
        lines.append(f"  {_vtype('bicycle')}")
    for i, arm in enumerate(inter.arms):
        moves = [(j, inter.turn(i, j)) for j in range(len(inter.arms))]
        moves = [(j, m) for j, m in moves if m in movements(inter, i)]
        total = sum(TURN_SHARE[m] for _, m in moves)
        arm_rate = veh_rate * (len(arm.in_lanes) + has_slip(inter, i)) / 3600.0
        for j, m in moves:
            p = min(arm_rate * TURN_SHARE[m] / total, 1.0)
            lines.append(f'  <flow id="f{i}_{j}" type="mix" begin="0" end="{duration_s}" '
                         f'probability="{p:.5f}" from="{network.first_edge(inter, i)}" '
                         f'to="{network.last_edge(inter, j)}" departLane="best" departSpeed="max"/>')
        bike_moves = [(j, m) for a, j, m in network.bike_connections(inter) if a == i]
        bike_total = sum(TURN_SHARE[m] for _, m in bike_moves)
        for j, m in bike_moves:
            p = min(arm_rate * VEHICLE_TYPES["bicycle"][6] * TURN_SHARE[m] / bike_total, 1.0)
            lines.append(f'  <flow id="b{i}_{j}" type="bicycle" begin="0" end="{duration_s}" '
                         f'probability="{p:.5f}" from="{network.first_edge(inter, i)}" '
                         f'to="{network.last_edge(inter, j)}" departLane="best" departSpeed="max"/>')
    if inter.pedestrians:
        n = len(inter.arms)
        for i in range(n):
            for j in range(n):
                if i != j:
                    p = ped_rate / 3600.0 / (n - 1)
                    lines.append(f'  <personFlow id="p{i}_{j}" begin="0" end="{duration_s}" '
                                 f'probability="{p:.5f}"><walk from="{network.first_edge(inter, i)}" '
                                 f'to="{network.last_edge(inter, j)}"/></personFlow>')
    lines.append("</routes>")
    path.write_text("\n".join(lines) + "\n")


def _heading(sumo_angle_deg: float) -> float:
    # SUMO: degrees clockwise from north; ours: radians counter-clockwise from +x.
    return math.atan2(math.cos(math.radians(sumo_angle_deg)), math.sin(math.radians(sumo_angle_deg)))


# Roadside perception range: agents farther from the centre are not recorded.
SENSOR_RANGE_M = 100.0
WARMUP_S = 120.0


def run(inter: Intersection, work_dir: Path, demand: str, seed: int, duration_s: float,
        warmup_s: float = WARMUP_S, start_epoch: float = 1_700_000_000.0,
        sensor_range_m: float = SENSOR_RANGE_M) -> Recording:
    work_dir.mkdir(parents=True, exist_ok=True)
    net_path = network.build_net(inter, work_dir)
    net = network.read_net(net_path)
    links = network.signal_links(inter, net)
    network.write_tls_additional(inter, links, work_dir / "tls.add.xml")
    write_routes(inter, demand, warmup_s + duration_s, work_dir / "routes.rou.xml")
    schedule = SignalSchedule(inter)
    map_data, extra = network.build_map(inter, net, links)
    heads = network.stop_line_heads(inter, net, links)

    libsumo.start(["sumo", "-n", str(net_path), "-r", str(work_dir / "routes.rou.xml"),
                   "-a", str(work_dir / "tls.add.xml"), "--step-length", str(DT),
                   "--seed", str(seed), "--no-step-log", "true", "--no-warnings", "true",
                   "--time-to-teleport", "120", "--collision.action", "warn",
                   "--begin", "0"])
    try:
        tracks, teleports, lanes_used = _record(inter, links, schedule, warmup_s, duration_s,
                                                sensor_range_m)
    finally:
        libsumo.close()
    first_tenths = round(warmup_s / DT)
    scene = _to_scene(inter, tracks, schedule, heads, map_data, duration_s, start_epoch,
                      first_tenths)
    scene.scene_id = f"{inter.intersection_id}_{demand}_s{seed}"
    return Recording(scene, inter, schedule, extra, heads, demand, seed, start_epoch, first_tenths,
                     teleports, lanes_used)


def _record(inter, links, schedule, warmup_s, duration_s, sensor_range_m):
    """Steps SUMO; returns per track key {type, size, steps: {k: (x, y, heading, speed,
    in view)}}, k counted from the first recorded step (negative in the warm-up)."""
    v, p = libsumo.vehicle, libsumo.person
    var = (libsumo.constants.VAR_POSITION, libsumo.constants.VAR_ANGLE,
           libsumo.constants.VAR_SPEED, libsumo.constants.VAR_LANE_ID)
    lanes_used: Dict[str, Tuple[str, Set[str]]] = {}
    tracks: Dict[str, dict] = {}
    current_key: Dict[str, str] = {}
    generation: Dict[str, int] = {}
    warm_steps = round(warmup_s / DT)
    total_steps = warm_steps + round(duration_s / DT)
    for step in range(total_steps):
        libsumo.simulationStep()
        tenths = step + 1  # simulation time after this step, in 0.1 s
        # SUMO reports after a step the state that governed that step, i.e. the
        # program at the step's start: vehicles react one 0.1 s step late.
        expected = network.state_string(schedule.phase_at(tenths - 1), links)
        actual = libsumo.trafficlight.getRedYellowGreenState(network.CENTRE)
        if actual != expected:
            raise RuntimeError(f"t={tenths / 10:.1f} s: SUMO shows {actual}, plan says {expected}")
        for vid in libsumo.simulation.getDepartedIDList():
            v.subscribe(vid, var)
        for pid in libsumo.simulation.getDepartedPersonIDList():
            p.subscribe(pid, var)
        # A teleported vehicle reappears elsewhere: it continues as a new track.
        for vid in libsumo.simulation.getStartingTeleportIDList():
            generation[vid] = generation.get(vid, 0) + 1
            current_key.pop(vid, None)
        # Warm-up steps are kept too: a vehicle's centre needs the path its front drove.
        k = step + 1 - warm_steps
        for kind, results in (("veh", v.getAllSubscriptionResults()),
                              ("ped", p.getAllSubscriptionResults())):
            for aid, values in results.items():
                x, y = values[var[0]]
                if abs(x) > 1e6 or abs(y) > 1e6:
                    continue  # off the network while teleporting
                key = current_key.get(aid)
                if key is None:
                    key = f"{kind}:{aid}:{generation.get(aid, 0)}"
                    current_key[aid] = key
                    if kind == "veh":
                        type_name = v.getTypeID(aid)
                        info = VEHICLE_TYPES[type_name]
                        tracks[key] = {"type": info[0], "size": info[1:4], "steps": {}}
                        lanes_used.setdefault(aid, (type_name, set()))
                    else:
                        tracks[key] = {"type": AGENT_PEDESTRIAN, "size": PEDESTRIAN_SIZE,
                                       "steps": {}}
                tracks[key]["steps"][k] = (x, y, _heading(values[var[1]]), values[var[2]],
                                           k >= 0 and math.hypot(x, y) <= sensor_range_m)
                if kind == "veh":
                    lanes_used[aid][1].add(values[var[3]])
    return tracks, sum(generation.values()), lanes_used


def _centre_from_front(front: np.ndarray, heading: np.ndarray, length: float) -> np.ndarray:
    """SUMO reports the front bumper. The centre trails it by length/2 along the
    path the front drove, which keeps the centre on the lane through turns; before
    the front has driven that far, step back along the heading."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(front, axis=0), axis=1))])
    target = arc - length / 2
    centre = np.stack([np.interp(target, arc, front[:, 0]), np.interp(target, arc, front[:, 1])], 1)
    early = target < 0
    back = -target[early]  # metres still to go back from the first recorded point
    centre[early, 0] = front[0, 0] - back * np.cos(heading[0])
    centre[early, 1] = front[0, 1] - back * np.sin(heading[0])
    return centre


def _to_scene(inter, tracks, schedule, heads, map_data: MapData, duration_s, start_epoch,
              first_tenths: int) -> Scene:
    """first_tenths: simulation time of the first recorded step, in 0.1 s."""
    n_steps = round(duration_s / DT) + 1

    def recorded(key):
        return [k for k, step in tracks[key]["steps"].items() if step[4]]

    keys = sorted((key for key in tracks if recorded(key)), key=lambda key: min(recorded(key)))
    n = len(keys)
    states = np.zeros((n, n_steps, STATE_DIM), dtype=np.float32)
    valid = np.zeros((n, n_steps), dtype=bool)
    types = np.zeros(n, dtype=np.int8)
    for a, key in enumerate(keys):
        tr = tracks[key]
        types[a] = tr["type"]
        length, width, _ = tr["size"]
        steps = sorted(tr["steps"])
        front = np.array([tr["steps"][k][:2] for k in steps])
        if tr["type"] != AGENT_PEDESTRIAN:
            centre = _centre_from_front(front, np.array([tr["steps"][k][2] for k in steps]), length)
        else:
            centre = front
        for (k, (x, y)) in zip(steps, centre):
            _, _, heading, speed, in_view = tr["steps"][k]
            if not in_view:
                continue
            c, s = math.cos(heading), math.sin(heading)
            states[a, k] = (x, y, heading, speed * c, speed * s, length, width)
            valid[a, k] = True
    n_heads = len(heads)
    colors = np.full((n_steps, n_heads, 3), LIGHT_UNKNOWN, dtype=np.int8)
    remaining = np.zeros((n_steps, n_heads, 3), dtype=np.float32)
    for k in range(n_steps):
        for h, head in enumerate(heads):
            for slot, (colour, tenths) in enumerate(schedule.colours(head["group"], first_tenths + k)):
                colors[k, h, slot] = colour
                remaining[k, h, slot] = tenths / 10.0
    return Scene(scene_id="", intersection_id=inter.intersection_id, geometry=inter.geometry,
                 dt=DT, timestamps=start_epoch + np.arange(n_steps) * DT,
                 agent_ids=np.arange(1, n + 1, dtype=np.int64), agent_types=types,
                 states=states, valid=valid,
                 light_positions=np.array([h["position"] for h in heads], dtype=np.float32),
                 light_directions=np.array([h["direction"] for h in heads], dtype=np.int8),
                 light_lane_ids=[h["lane_id"] for h in heads], light_colors=colors,
                 light_remaining=remaining, map=map_data)

