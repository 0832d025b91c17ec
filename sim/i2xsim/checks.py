"""Consistency checks of one recording folder against the data contract; the
tests run them on the committed sample, `build_dataset --check` on every
recording it writes. Each raises CheckError naming the recording and the fault."""
from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from matplotlib.path import Path as PolygonPath
from scipy.spatial import cKDTree

from . import canlog, dbc, mapjson, v2xseq
from .scene import AGENT_BICYCLE, AGENT_PEDESTRIAN, SIGNAL_MOVE_NAMES, Scene
from .signals import COLOR_OF_EVENT

LANE_TOLERANCE_M = 2.0


class CheckError(AssertionError):
    pass


def _require(ok: bool, folder: Path, message: str) -> None:
    if not ok:
        raise CheckError(f"{Path(folder).name}: {message}")


def schema_and_grid(folder: Path, scene: Scene) -> None:
    with open(folder / "tracks.csv") as f:
        reader = csv.reader(f)
        _require(next(reader) == v2xseq.TRACK_COLUMNS, folder, "tracks.csv header")
        stamps = sorted({round(float(r[1]) * 10) for r in reader})
    with open(folder / "traffic_lights.csv") as f:
        _require(next(csv.reader(f)) == v2xseq.LIGHT_COLUMNS, folder, "traffic_lights.csv header")
    _require(bool(np.all(np.diff(stamps) == 1)), folder, "track timestamps are not every 0.1 s")
    _require(bool(np.allclose(np.diff(scene.timestamps), 0.1, atol=1e-6)), folder, "scene grid")


def countdown(folder: Path, scene: Scene) -> int:
    """Remaining times fall by 0.1 s a step and roll over into the announced next
    colour and duration. Returns the number of colour changes seen."""
    colors, remain = scene.light_colors, np.round(scene.light_remaining * 10).astype(int)
    _require(scene.light_positions.shape[0] > 0 and bool(np.all(colors > 0)), folder,
             "a light head without a known colour")
    changes = 0
    for k in range(1, scene.num_steps):
        same = colors[k, :, 0] == colors[k - 1, :, 0]
        _require(bool(np.all(remain[k, same, 0] == remain[k - 1, same, 0] - 1)), folder,
                 f"remaining time does not count down at step {k}")
        _require(bool(np.all(remain[k - 1, ~same, 0] == 1)), folder, f"early change at step {k}")
        _require(bool(np.all(colors[k, ~same, 0] == colors[k - 1, ~same, 1])), folder,
                 f"unannounced colour at step {k}")
        _require(bool(np.all(remain[k, ~same, 0] == remain[k - 1, ~same, 1])), folder,
                 f"new colour's duration differs from the announced one at step {k}")
        changes += int((~same).sum())
    return changes


def head_groups(folder: Path, scene: Scene):
    """Signal group of every light head, from the map's connectors."""
    lanes = json.loads((folder / "map.json").read_text())["LANE"]
    groups = []
    for lane_id, direction in zip(scene.light_lane_ids, scene.light_directions):
        found = {e["signal_group"] for e in lanes.values()
                 if e["is_intersection"] and e["predecessors"] == [lane_id]
                 and e["turn_direction"] == SIGNAL_MOVE_NAMES[direction]}
        _require(len(found) == 1, folder,
                 f"head {lane_id}/{SIGNAL_MOVE_NAMES[direction]}: groups {found}")
        groups.append(found.pop())
    return groups


def can_agrees_with_lights(folder: Path, scene: Scene, log_name: str = "can.log") -> None:
    """The candump log follows the DBC, is aligned with the tracks, and tells the
    same colours and remaining times as the light CSV, frame by frame."""
    raw = list(canlog.read(folder / log_name))
    frames = list(canlog.decode(raw))
    beats = [f for f in frames if f["name"] == "CTRL_HEARTBEAT"]
    _require(len(beats) == scene.num_steps, folder, "one heartbeat per step")
    _require(bool(np.allclose([b["timestamp"] for b in beats], scene.timestamps, atol=1e-6)),
             folder, "heartbeats not aligned with the tracks")
    for a, b in zip(beats, beats[1:]):
        _require(b["alive_counter"] == (a["alive_counter"] + 1) % 256, folder, "alive counter")
    _require(all(dbc.crc8_sae_j1850(fr.data[:7]) == fr.data[7] for fr in raw if fr.frame_id == 767),
             folder, "heartbeat CRC")
    per_step = defaultdict(dict)
    step = -1
    for f in frames:
        if f["name"] == "CTRL_HEARTBEAT":
            step += 1
            continue
        _require(step >= 0 and 0 <= f["timestamp"] - scene.timestamps[step] < 0.01, folder,
                 "state frame outside its heartbeat's step")
        per_step[step][int(f["group_id"])] = f
        _require(f["min_end"] <= f["likely_end"] <= f["max_end"], folder, "min <= likely <= max")
    n = scene.num_steps
    for h, g in enumerate(head_groups(folder, scene)):
        _require(all(g in per_step[k] for k in range(n)), folder, f"group {g} missing in a step")
        events = [int(per_step[k][g]["event_state"]) for k in range(n)]
        likely = [round(per_step[k][g]["likely_end"] * 10) for k in range(n)]
        colour = [COLOR_OF_EVENT[e] for e in events]
        _require(colour == list(scene.light_colors[:, h, 0]), folder, f"head {h}: colours differ")
        for k in range(1, n):
            if events[k] == events[k - 1]:
                _require(likely[k] == likely[k - 1] - 1, folder, f"group {g}: likely_end at {k}")
            else:
                _require(likely[k - 1] == 1, folder, f"group {g}: state changed early at {k}")
        # The CSV's remaining time is the time to the next colour change in the CAN stream.
        remain = np.round(scene.light_remaining[:, h, 0] * 10).astype(int)
        change_at = None
        for k in range(n - 1, -1, -1):
            if k + 1 < n and colour[k + 1] != colour[k]:
                change_at = k + 1
            if change_at is not None:
                _require(remain[k] == change_at - k, folder, f"head {h}: remaining at step {k}")
            else:
                _require(remain[k] >= max(likely[k], n - k), folder, f"head {h}: remaining at {k}")


def vehicles_on_lanes(folder: Path, scene: Scene) -> int:
    """Every vehicle inside the junction polygon lies within 2 m of a lane
    centerline. Returns how many vehicle states were inside."""
    extra = mapjson.load_extra(folder / "map.json")
    polygon = PolygonPath(np.asarray(extra["junction_polygon"]))
    points = []
    for lane in scene.map.lanes.values():
        c = lane.centerline.astype(float)
        for a, b in zip(c[:-1], c[1:]):
            n = max(int(np.ceil(np.linalg.norm(b - a) / 0.1)), 1)
            points.append(a + (b - a) * np.linspace(0, 1, n + 1)[:, None])
    tree = cKDTree(np.concatenate(points))
    vehicles = scene.agent_types != AGENT_PEDESTRIAN
    xy = scene.states[vehicles][..., :2][scene.valid[vehicles]]
    inside = xy[polygon.contains_points(xy)]
    if len(inside):
        distance, _ = tree.query(inside)
        worst = int(np.argmax(distance))
        _require(distance[worst] < LANE_TOLERANCE_M, folder,
                 f"vehicle at {inside[worst]} is {distance[worst]:.2f} m from every lane")
    return len(inside)


def map_is_consistent(folder: Path, scene: Scene) -> None:
    lanes = scene.map.lanes
    for lane in lanes.values():
        steps = np.linalg.norm(np.diff(lane.centerline, axis=0), axis=1)
        _require(float(steps.max()) <= 1.0, folder, f"lane {lane.lane_id} sampled coarser than 1 m")
        _require(all(p in lanes for p in lane.predecessors + lane.successors), folder,
                 f"lane {lane.lane_id}: dangling predecessor or successor")
        for nb in (lane.l_neighbor_id, lane.r_neighbor_id):
            _require(nb is None or nb in lanes, folder, f"lane {lane.lane_id}: dangling neighbour")
        if lane.is_intersection and lane.has_traffic_control:
            _require(lane.signal_group is not None and 1 <= lane.signal_group <= 32, folder,
                     f"lane {lane.lane_id}: signal group")
    _require(scene.map.diameter > 10.0, folder, "intersection diameter")


def slip_roads_and_bike_lanes(folder: Path, scene: Scene) -> int:
    """Slip roads are chained RIGHT lanes outside the signal's control; where the
    map has bicycle lanes every cyclist rides within 2 m of one (or of a bicycle
    crossing), and every bicycle crossing has a signal group. Returns the number
    of cyclist states checked."""
    lanes = scene.map.lanes
    extra = mapjson.load_extra(folder / "map.json")
    for slip, entry in extra.get("slip_roads", {}).items():
        chain = entry["lanes"]
        _require(chain[1] == slip and len(chain) == 3, folder, f"slip road {slip}: lanes {chain}")
        for a, b in zip(chain, chain[1:]):
            _require(b in lanes[a].successors and a in lanes[b].predecessors, folder,
                     f"slip road {slip}: {a} does not lead to {b}")
        for lid in chain:
            ln = lanes[lid]
            _require(SIGNAL_MOVE_NAMES[ln.turn_direction] == "RIGHT" and ln.is_intersection
                     and not ln.has_traffic_control and ln.signal_group is None, folder,
                     f"slip road lane {lid} is not an uncontrolled right turn")
    bike = [ln for ln in lanes.values() if ln.lane_type == "BIKE"]
    for cid, crossing in extra.get("bicycle_crossings", {}).items():
        _require(cid in lanes and lanes[cid].lane_type == "BIKE" and lanes[cid].has_traffic_control
                 and crossing["signal_group"] == lanes[cid].signal_group is not None, folder,
                 f"bicycle crossing {cid}")
    if not bike:
        return 0
    tree = cKDTree(np.concatenate([_dense(ln.centerline) for ln in bike]))
    cyclists = scene.agent_types == AGENT_BICYCLE
    xy = scene.states[cyclists][..., :2][scene.valid[cyclists]]
    if len(xy):
        distance, _ = tree.query(xy)
        worst = int(np.argmax(distance))
        _require(distance[worst] < LANE_TOLERANCE_M, folder,
                 f"cyclist at {xy[worst]} is {distance[worst]:.2f} m from every bicycle lane")
    return len(xy)


def _dense(centerline: np.ndarray, step: float = 0.1) -> np.ndarray:
    c = centerline.astype(float)
    parts = [c[:1]]
    for a, b in zip(c[:-1], c[1:]):
        n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        parts.append(a + (b - a) * np.linspace(0, 1, n + 1)[1:, None])
    return np.concatenate(parts)


def check_recording(folder: Path, scene: Scene) -> None:
    schema_and_grid(folder, scene)
    countdown(folder, scene)
    can_agrees_with_lights(folder, scene)
    if (folder / "can_fd.log").exists():
        can_agrees_with_lights(folder, scene, "can_fd.log")
    vehicles_on_lanes(folder, scene)
    map_is_consistent(folder, scene)
    slip_roads_and_bike_lanes(folder, scene)
