"""Loaders for real recordings no one here wrote (../shared/data/real/):

- SinD (drone, 10 Hz = every 3rd frame of 29.97 Hz): pedestrian (and, where the
  files exist, vehicle) tracks, traffic-light change rows, Lanelet2 maps;
- VTP-TL (drone video, about 30 fps): vehicle tracks in image pixels with the
  state of the governing light and the time spent in it.

Bad rows follow the rules of v2xseq.py (reported as file:line with a cause,
skipped; a missing column stops; a track that loses every row is reported).
What the files do not say is marked, never guessed: a light's position is NaN,
a remaining time that the recording does not show is -1 with colour UNKNOWN,
an agent size that is not recorded is 0.
"""
from __future__ import annotations

import csv
import glob
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from .scene import (AGENT_BICYCLE, AGENT_BUS, AGENT_CAR, AGENT_MOTORCYCLE, AGENT_PEDESTRIAN,
                    AGENT_TRUCK, LIGHT_GREEN, LIGHT_RED, LIGHT_UNKNOWN, LIGHT_YELLOW, MOVE_LEFT,
                    MOVE_PEDESTRIAN, MOVE_RIGHT, MOVE_STRAIGHT, MOVE_UNKNOWN, MOVE_UTURN,
                    STATE_DIM, Lane, MapData, Scene)
from .v2xseq import MAX_ABS_COORD_M, MAX_SPEED_MPS, LoadError, LoadReport

SIND_DT = 3 / 29.97
SIND_LIGHT = {0: LIGHT_RED, 1: LIGHT_GREEN, 3: LIGHT_YELLOW}
SIND_TYPES = {"car": AGENT_CAR, "truck": AGENT_TRUCK, "bus": AGENT_BUS,
              "motorcycle": AGENT_MOTORCYCLE, "tricycle": AGENT_MOTORCYCLE,
              "bicycle": AGENT_BICYCLE, "pedestrian": AGENT_PEDESTRIAN}
PED_COLUMNS = ["track_id", "frame_id", "timestamp_ms", "agent_type", "x", "y", "vx", "vy"]
VEH_COLUMNS = PED_COLUMNS + ["yaw_rad", "length", "width"]
PEDESTRIAN_SIZE_M = 0.5
EARTH_RADIUS_M = 6378137.0

# VTP-TL light states as the recording shows them: state 2 lasts 3 s and always
# sits between 0 and 1 in the order 0 -> 2 -> 1, while 1 -> 0 happens directly,
# so 0 is green, 2 yellow, 1 red.
VTP_LIGHT = {0: LIGHT_GREEN, 1: LIGHT_RED, 2: LIGHT_YELLOW}
VTP_COLUMNS = 9
STANDING_PX_PER_S = 5.0  # below one pixel of jitter per frame


# ----------------------------------------------------------------------------- shared

def _track_id(text: str) -> Optional[int]:
    digits = text.strip().lstrip("PpVv")
    try:
        return int(float(digits))
    except ValueError:
        return None


class _TrackTable:
    """Accepts rows of tracks on an integer frame grid under the common rules."""

    def __init__(self, name: str, report: LoadReport):
        self.name, self.report = name, report
        self.rows: Dict[int, Dict[int, List[float]]] = {}
        self.types: Dict[int, int] = {}
        self.first_line: Dict[int, int] = {}

    def add(self, line: int, tid: int, frame: int, agent_type: int, state: List[float]) -> None:
        self.first_line.setdefault(tid, line)
        if not all(math.isfinite(v) for v in state):
            self.report.add(self.name, line, "non-finite value", f"NaN or infinity in track {tid}")
            return
        if abs(state[0]) > MAX_ABS_COORD_M or abs(state[1]) > MAX_ABS_COORD_M:
            self.report.add(self.name, line, "absurd value", f"position ({state[0]}, {state[1]})")
            return
        frames = self.rows.get(tid)
        if frames:
            last = max(frames)
            if frame <= last:
                cause = "duplicate id in frame" if frame in frames else "non-monotonic timestamp"
                self.report.add(self.name, line, cause, f"track {tid} frame {frame} after {last}")
                return
        self.rows.setdefault(tid, {})[frame] = state
        self.types.setdefault(tid, agent_type)
        self.report.rows_used += 1

    def finish(self) -> None:
        for tid, line in self.first_line.items():
            if tid not in self.rows:
                self.report.add(self.name, line, "track lost", f"every row of track {tid} was rejected")


def causal_velocity(frames: np.ndarray, xy: np.ndarray, dt: float, lag: int = 1) -> np.ndarray:
    """Backward differences, the only velocity a predictor may see at "now": at
    frame f, (p(f) - p(g)) / ((f - g) dt) with g the newest observed frame at
    least `lag` frames back (or, when none is that old, the newest earlier one).
    A track's first row has no earlier position: its velocity is 0."""
    vel = np.zeros_like(xy, dtype=np.float64)
    for i in range(1, len(frames)):
        j = int(np.searchsorted(frames, frames[i] - lag, side="right")) - 1
        j = min(max(j, 0), i - 1)
        vel[i] = (xy[i] - xy[j]) / ((frames[i] - frames[j]) * dt)
    return vel


def causal_headings(vel: np.ndarray, still: float) -> np.ndarray:
    """Direction of motion; a step slower than `still` keeps the last heading (0 at first)."""
    out = np.zeros(len(vel))
    last = 0.0
    for i, v in enumerate(vel):
        if math.hypot(v[0], v[1]) > still:
            last = math.atan2(v[1], v[0])
        out[i] = last
    return out


def _light_sequences(events: List[Tuple[int, int]], frames: np.ndarray, dt: float):
    """Per frame (current colour, remaining s, next colour, its duration s, third
    colour, -1) from change events (frame, colour) sorted by frame. Times the
    events do not bound are -1 with colour UNKNOWN."""
    n = len(frames)
    colors = np.full((n, 3), LIGHT_UNKNOWN, dtype=np.int8)
    remain = np.full((n, 3), -1.0, dtype=np.float32)
    starts = np.array([f for f, _ in events])
    values = [c for _, c in events]
    for i, f in enumerate(frames):
        k = int(np.searchsorted(starts, f, side="right")) - 1
        if k < 0:
            continue
        colors[i, 0] = values[k]
        if k + 1 < len(events):
            remain[i, 0] = (starts[k + 1] - f) * dt
            colors[i, 1] = values[k + 1]
            if k + 2 < len(events):
                remain[i, 1] = (starts[k + 2] - starts[k + 1]) * dt
                colors[i, 2] = values[k + 2]
    return colors, remain


def _scene(scene_id, intersection, geometry, dt, frames, timestamps, table: _TrackTable,
           light_names, light_dirs, light_positions, colors, remain, map_data=None,
           units="m", recorded: Optional[Dict[int, Dict[int, Tuple[float, float]]]] = None) -> Scene:
    """frames: the recording's own frame numbers kept, one per scene step;
    recorded: the recording's own velocity per track and frame, when the states
    carry causal differences instead (kept for the recorded-velocity CV)."""
    index = {int(f): i for i, f in enumerate(frames)}
    ids = sorted(table.rows)
    states = np.zeros((len(ids), len(frames), STATE_DIM), dtype=np.float32)
    valid = np.zeros((len(ids), len(frames)), dtype=bool)
    for a, tid in enumerate(ids):
        for f, st in table.rows[tid].items():
            if f in index:
                states[a, index[f]] = st
                valid[a, index[f]] = True
    scene = Scene(scene_id=scene_id, intersection_id=intersection, geometry=geometry, dt=dt,
                  timestamps=np.asarray(timestamps, dtype=np.float64),
                  agent_ids=np.array(ids, dtype=np.int64),
                  agent_types=np.array([table.types[i] for i in ids], dtype=np.int8),
                  states=states, valid=valid,
                  light_positions=np.asarray(light_positions, dtype=np.float32).reshape(-1, 2),
                  light_directions=np.array(light_dirs, dtype=np.int8), light_lane_ids=light_names,
                  light_colors=colors, light_remaining=remain, map=map_data, units=units)
    if recorded is not None:
        rec = np.zeros((len(ids), len(frames), 2), dtype=np.float32)
        for a, tid in enumerate(ids):
            for f, v in recorded.get(tid, {}).items():
                if f in index:
                    rec[a, index[f]] = v
        scene.recorded_velocity = rec
    scene.validate()
    return scene


def _csv_rows(path: Path, columns: List[str]):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise LoadError(f"{path}:1: empty file")
        missing = [c for c in columns if c not in header]
        if missing:
            raise LoadError(f"{path}:1: missing column(s) {', '.join(missing)}")
        for cells in reader:
            if not cells or all(not c.strip() for c in cells):
                continue
            if len(cells) != len(header):
                yield reader.line_num, None, header, cells
            else:
                yield reader.line_num, dict(zip(header, cells)), header, cells


# ----------------------------------------------------------------------------- SinD

def _read_sind_tracks(path: Path, table: _TrackTable, vehicles: bool) -> None:
    report = table.report
    columns = VEH_COLUMNS if vehicles else PED_COLUMNS
    for line, row, header, cells in _csv_rows(path, columns):
        report.rows_read += 1
        if row is None:
            report.add(str(path), line, "malformed row", f"{len(cells)} fields, expected {len(header)}")
            continue
        tid = _track_id(row["track_id"])
        try:
            frame = int(row["frame_id"])
            numbers = [float(row[c]) for c in columns[4:]]
        except ValueError as e:
            report.add(str(path), line, "bad number", str(e))
            continue
        if tid is None:
            report.add(str(path), line, "bad number", f"track_id {row['track_id']!r}")
            continue
        table.first_line.setdefault(tid + (1_000_000 if vehicles else 0), line)
        agent_type = SIND_TYPES.get(row["agent_type"].strip().lower())
        if agent_type is None:
            report.add(str(path), line, "unknown type", f"agent_type {row['agent_type']!r}")
            continue
        x, y, vx, vy = numbers[:4]
        if math.isfinite(vx) and math.isfinite(vy) and math.hypot(vx, vy) > MAX_SPEED_MPS:
            report.add(str(path), line, "absurd value", f"speed {math.hypot(vx, vy):.1f} m/s")
            continue
        if vehicles:
            heading, length, width = numbers[4:7]
        else:
            heading = math.atan2(vy, vx) if math.hypot(vx, vy) > 0.05 else 0.0
            length = width = PEDESTRIAN_SIZE_M
        # Vehicle ids get an offset so they never collide with pedestrian ids.
        table.add(line, tid + (1_000_000 if vehicles else 0), frame, agent_type,
                  [x, y, heading, vx, vy, length, width])


def _read_sind_lights(path: Path, report: LoadReport):
    """Change events per light column: {name: [(frame, colour)]}."""
    events: Dict[str, List[Tuple[int, int]]] = {}
    names: List[str] = []
    last_frame = None
    for line, row, header, cells in _csv_rows(path, ["timestamp(ms)"]):
        report.rows_read += 1
        if not names:
            names = [h for h in header if "light" in h.lower()]
            if not names:
                raise LoadError(f"{path}:1: no traffic-light column")
            events = {n: [] for n in names}
        if row is None:
            report.add(str(path), line, "malformed row", f"{len(cells)} fields, expected {len(header)}")
            continue
        try:
            stamp_ms = float(row["timestamp(ms)"])
            states = [int(float(row[n])) for n in names]
        except ValueError as e:
            report.add(str(path), line, "bad number", str(e))
            continue
        if any(s not in SIND_LIGHT for s in states):
            report.add(str(path), line, "unknown name", f"light state not in 0/1/3: {states}")
            continue
        if not math.isfinite(stamp_ms):
            report.add(str(path), line, "non-finite value", "timestamp(ms)")
            continue
        # The first 10 Hz track frame showing the new state. RawFrameID does not
        # follow the tracks' frame_id (its zero differs), the timestamps do.
        frame = math.ceil(stamp_ms / (SIND_DT * 1000.0) - 1e-6)
        if last_frame is not None and frame < last_frame:
            report.add(str(path), line, "non-monotonic timestamp", f"{stamp_ms} ms after a later row")
            continue
        last_frame = frame
        for n, s in zip(names, states):
            seq = events[n]
            colour = SIND_LIGHT[s]
            if seq and seq[-1][0] == frame:
                seq[-1] = (frame, colour)  # a repeated row, or a correction at the same frame
            elif not seq or seq[-1][1] != colour:
                seq.append((frame, colour))
        report.rows_used += 1
    return names, events


def load_sind_map(osm_path: Path) -> MapData:
    """Lanelet2 map: one lane per lanelet, centerline halfway between its bounds.
    SinD maps put local metres into lat/lon around (0, 0); the spherical scale
    turns them back into the tracks' frame."""
    root = ET.parse(osm_path).getroot()
    nodes = {}
    for n in root.iter("node"):
        lat, lon = math.radians(float(n.get("lat"))), math.radians(float(n.get("lon")))
        nodes[n.get("id")] = (EARTH_RADIUS_M * lon, EARTH_RADIUS_M * lat)
    ways = {w.get("id"): [nodes[nd.get("ref")] for nd in w.iter("nd")] for w in root.iter("way")}
    lanes: Dict[str, Lane] = {}
    bounds = {}
    for rel in root.iter("relation"):
        tags = {t.get("k"): t.get("v") for t in rel.iter("tag")}
        if tags.get("type") != "lanelet":
            continue
        members = {m.get("role"): m.get("ref") for m in rel.iter("member") if m.get("type") == "way"}
        if "left" not in members or "right" not in members:
            continue
        left, right = np.array(ways[members["left"]]), np.array(ways[members["right"]])
        centre = 0.5 * (_resample_n(left, 64) + _resample_n(right, 64))
        lid = rel.get("id")
        lanes[lid] = Lane(lid, _resample_step(centre, 1.0).astype(np.float32),
                          _turn_of(centre), is_intersection="_to_" in tags.get("name", ""),
                          has_traffic_control=False)
        bounds[lid] = (members["left"], members["right"])
    ends = {lid: (tuple(ways[l][-1]), tuple(ways[r][-1])) for lid, (l, r) in bounds.items()}
    starts = {lid: (tuple(ways[l][0]), tuple(ways[r][0])) for lid, (l, r) in bounds.items()}
    for a, end in ends.items():
        for b, start in starts.items():
            if a != b and end == start:
                lanes[a].successors.append(b)
                lanes[b].predecessors.append(a)
    inside = [ln.centerline for ln in lanes.values() if ln.is_intersection] or \
             [ln.centerline for ln in lanes.values()]
    pts = np.concatenate(inside)
    centre = pts.mean(axis=0)
    return MapData(lanes, centre.astype(np.float32),
                   float(2 * np.max(np.linalg.norm(pts - centre, axis=1))))


def _resample_n(points: np.ndarray, n: int) -> np.ndarray:
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    t = np.linspace(0, s[-1], n)
    return np.stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])], axis=1)


def _resample_step(points: np.ndarray, step: float) -> np.ndarray:
    length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    return _resample_n(points, max(int(math.ceil(length / step)) + 1, 2))


def _turn_of(centre: np.ndarray) -> int:
    d0, d1 = centre[1] - centre[0], centre[-1] - centre[-2]
    turn = math.degrees(math.atan2(d0[0] * d1[1] - d0[1] * d1[0], float(d0 @ d1)))
    if abs(turn) < 30:
        return MOVE_STRAIGHT
    if abs(turn) > 150:
        return MOVE_UTURN
    return MOVE_LEFT if turn > 0 else MOVE_RIGHT


SIND_VELOCITIES = ("causal", "recorded")


def load_sind(recording_dir: Path, report: Optional[LoadReport] = None,
              osm_path: Optional[Path] = None, velocity: str = "causal") -> Scene:
    """One SinD recording folder: Ped_smoothed_tracks.csv (and
    Veh_smoothed_tracks.csv if present), the TrafficLight*.csv / Traffic_Lights.csv
    change rows, and the city's .osm map from the parent folder unless given
    (a folder without one loads with no map and counts "missing map" in the report).

    velocity "causal" (default): the states carry backward differences of the
    positions (causal_velocity) and pedestrian headings follow them; the tracks'
    own vx, vy (smoothed over past and future frames) stay in
    Scene.recorded_velocity. "recorded": the states carry the tracks' own."""
    if velocity not in SIND_VELOCITIES:
        raise LoadError(f"velocity {velocity!r}: expected one of {', '.join(SIND_VELOCITIES)}")
    folder = Path(recording_dir)
    report = report if report is not None else LoadReport()
    track_files = [(folder / "Ped_smoothed_tracks.csv", False), (folder / "Veh_smoothed_tracks.csv", True)]
    present = [(p, v) for p, v in track_files if p.exists()]
    if not present:
        raise LoadError(f"{folder}: no Ped_smoothed_tracks.csv or Veh_smoothed_tracks.csv")
    table = _TrackTable(str(folder), report)
    for path, vehicles in present:
        table.name = str(path)
        _read_sind_tracks(path, table, vehicles)
        table.finish()
        table.first_line.clear()
    if not table.rows:
        raise LoadError(f"{folder}: no usable track row")
    recorded = {tid: {f: (st[3], st[4]) for f, st in rows.items()} for tid, rows in table.rows.items()}
    if velocity == "causal":
        _make_causal(table, SIND_DT, lag=1, still=0.05, keep_heading_of=lambda tid: tid >= 1_000_000)
    first = min(min(r) for r in table.rows.values())
    last = max(max(r) for r in table.rows.values())
    frames = np.arange(first, last + 1)
    light_files = sorted(glob.glob(str(folder / "Traffic*ight*.csv")))
    names: List[str] = []
    colors = np.zeros((len(frames), 0, 3), np.int8)
    remain = np.zeros((len(frames), 0, 3), np.float32)
    if light_files:
        names, events = _read_sind_lights(Path(light_files[0]), report)
        per_light = [_light_sequences(events[n], frames, SIND_DT) for n in names]
        colors = np.stack([c for c, _ in per_light], axis=1)
        remain = np.stack([r for _, r in per_light], axis=1)
    dirs = [MOVE_PEDESTRIAN if "pedestrian" in n.lower() else MOVE_UNKNOWN for n in names]
    if osm_path is None:
        maps = sorted(folder.parent.glob("*.osm"))
        osm_path = maps[0] if maps else None
        if osm_path is None:
            report.add(str(folder), 0, "missing map", f"no .osm in {folder.parent}; give the map path (--map)")
    elif not Path(osm_path).exists():
        raise LoadError(f"{osm_path}: no such map file")
    map_data = load_sind_map(Path(osm_path)) if osm_path is not None else None
    return _scene(f"sind_{folder.name}", f"sind_{folder.parent.name}", "sind", SIND_DT, frames,
                  frames * SIND_DT, table, names, dirs, np.full((len(names), 2), np.nan), colors, remain, map_data,
                  recorded=recorded if velocity == "causal" else None)


def _make_causal(table: _TrackTable, dt: float, lag: int, still: float, keep_heading_of=lambda tid: False) -> None:
    """Replaces every row's velocity (and, unless keep_heading_of(track), heading)
    by causal_velocity / causal_headings over the track's own frames."""
    for tid, rows in table.rows.items():
        frames = np.array(sorted(rows))
        xy = np.array([rows[int(f)][:2] for f in frames], dtype=np.float64)
        vel = causal_velocity(frames, xy, dt, lag)
        heads = causal_headings(vel, still)
        for f, v, h in zip(frames, vel, heads):
            st = rows[int(f)]
            heading = st[2] if keep_heading_of(tid) else h
            rows[int(f)] = [st[0], st[1], heading, float(v[0]), float(v[1]), st[5], st[6]]


# ----------------------------------------------------------------------------- VTP-TL

def load_vtp_tl(path: Path, report: Optional[LoadReport] = None, metres_per_px: float = 1.0,
                fps: float = 30.0, frame_step: int = 1) -> Scene:
    """A VTP-TL track file (tab separated: frame, agent id, x px, y px, light id,
    two unused, light state, seconds in state). Positions are pixels times
    metres_per_px (default 1: the scene is in pixels, Scene.units = "px");
    frame_step keeps every n-th video frame (D2-TPred's protocol uses 9).
    Velocities are backward differences over one scene step (frame_step video
    frames, causal_velocity: never the frame after "now"); headings follow them
    and hold while the vehicle stands (below STANDING_PX_PER_S)."""
    path = Path(path)
    report = report if report is not None else LoadReport()
    name = str(path)
    table = _TrackTable(name, report)
    lights: Dict[int, Dict[int, Tuple[int, float, int]]] = {}  # light -> frame -> (state, elapsed, line)
    governed: Dict[int, List[Tuple[int, int]]] = {}  # light -> (track, frame) it governs
    with open(path) as f:
        for line, text in enumerate(f, 1):
            if not text.strip():
                continue
            report.rows_read += 1
            cells = text.split()
            if len(cells) != VTP_COLUMNS:
                report.add(name, line, "malformed row", f"{len(cells)} fields, expected {VTP_COLUMNS}")
                continue
            try:
                frame_f, aid, x, y, light, _, _, state, elapsed = (float(c) for c in cells)
            except ValueError as e:
                report.add(name, line, "bad number", str(e))
                continue
            if not all(math.isfinite(v) for v in (frame_f, aid, light, state, elapsed)) \
                    or frame_f != int(frame_f) or frame_f < 0:
                report.add(name, line, "bad number", f"frame {frame_f} or id/light/state not finite")
                continue
            if int(state) not in VTP_LIGHT or state != int(state):
                report.add(name, line, "unknown name", f"light state {state}")
                continue
            frame = int(frame_f)
            before = report.rows_used
            table.add(line, int(aid), frame, AGENT_CAR, [x * metres_per_px, y * metres_per_px])
            if report.rows_used == before:
                continue
            governed.setdefault(int(light), []).append((int(aid), frame))
            seen = lights.setdefault(int(light), {}).get(frame)
            if seen is not None and seen[0] != int(state):
                report.add(name, line, "conflicting light state",
                           f"light {int(light)} frame {frame}: {int(state)} here, {seen[0]} on line {seen[2]}")
            elif seen is None:
                lights[int(light)][frame] = (int(state), elapsed, line)
    table.finish()
    if not table.rows:
        raise LoadError(f"{path}: no usable track row")
    dt = 1.0 / fps
    for rows in table.rows.values():
        for f, st in rows.items():
            rows[f] = [st[0], st[1], 0.0, 0.0, 0.0, 0.0, 0.0]
    _make_causal(table, dt, lag=frame_step, still=STANDING_PX_PER_S * metres_per_px)
    first = min(min(r) for r in table.rows.values())
    last = max(max(r) for r in table.rows.values())
    frames = np.arange(first - first % frame_step, last + 1, frame_step)
    light_ids = sorted(lights)
    per_light = []
    positions = []
    for lid in light_ids:
        obs = lights[lid]
        known = sorted(obs)
        # A change is dated by the first frame showing the new state minus its time in state.
        events: List[Tuple[int, int]] = []
        for f in known:
            state, elapsed, _ = obs[f]
            colour = VTP_LIGHT[state]
            if not events or events[-1][1] != colour:
                start = f - int(round(elapsed * fps))
                if events:
                    start = max(start, events[-1][0] + 1)
                events.append((start, colour))
        colors, remain = _light_sequences(events, frames, dt)
        # Before the first known frame the light is unknown, not the first colour.
        colors[frames < known[0]] = LIGHT_UNKNOWN
        remain[frames < known[0]] = -1.0
        per_light.append((colors, remain))
        positions.append(_stop_position(table, lights[lid], governed[lid], metres_per_px))
    colors = np.stack([c for c, _ in per_light], axis=1) if per_light else np.zeros((len(frames), 0, 3), np.int8)
    remain = np.stack([r for _, r in per_light], axis=1) if per_light else np.zeros((len(frames), 0, 3), np.float32)
    return _scene(f"vtp_{path.stem}", f"vtp_{path.stem}", "vtp-tl", dt * frame_step, frames,
                  frames * dt, table, [f"light_{i}" for i in light_ids],
                  [MOVE_UNKNOWN] * len(light_ids), positions, colors, remain,
                  units="m" if metres_per_px != 1.0 else "px")


def _stop_position(table: _TrackTable, light_states, governed, metres_per_px) -> Tuple[float, float]:
    """Where vehicles wait at this light: the median position of the vehicles it
    governs while they stand still at red. NaN when none does."""
    stopped = []
    for tid, f in governed:
        st = table.rows.get(tid, {}).get(f)
        if st is None or VTP_LIGHT[light_states[f][0]] != LIGHT_RED:
            continue
        if math.hypot(st[3], st[4]) < STANDING_PX_PER_S * metres_per_px:
            stopped.append(st[:2])
    if not stopped:
        return (math.nan, math.nan)
    return tuple(np.median(np.array(stopped), axis=0))
