"""Tracks and traffic-light CSVs in the V2X-Seq schemas (DESIGN.md contract 1):
writers for our recordings and loaders for ours and for real V2X-Seq files.

Loader rules for bad input (every case is reported as file:line, cause, message,
counted per cause in LoadReport, and raised at once with strict=True):
- a missing column, or an empty file, stops the load (LoadError);
- a bad row is skipped: wrong field count, a number that does not parse, NaN or
  infinity, an absurd value (|x|,|y| > 1e5 m, speed > 100 m/s, size outside
  (0, 30] m), an unknown type or colour, a timestamp off the 10 Hz grid, a
  timestamp at or before the same track's previous row (duplicate id in one
  frame, or non-monotonic time);
- a track never disappears silently: if every row of a track was skipped, that
  is reported too ("track lost").
"""
from __future__ import annotations

import csv
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from .scene import (AGENT_BICYCLE, AGENT_BUS, AGENT_CAR, AGENT_MOTORCYCLE, AGENT_PEDESTRIAN,
                    AGENT_TRUCK, AGENT_TYPE_NAMES, LIGHT_COLOR_NAMES, LIGHT_UNKNOWN, MOVE_NAMES,
                    STATE_DIM, Scene)

TRACK_COLUMNS = ["city", "timestamp", "id", "type", "sub_type", "tag", "x", "y", "z", "length",
                 "width", "height", "theta", "v_x", "v_y", "intersect_id"]
LIGHT_COLUMNS = ["city", "timestamp", "x", "y", "direction", "lane_id", "color_1", "remain_1",
                 "color_2", "remain_2", "color_3", "remain_3", "intersect_id"]

SUB_TYPE_NAMES = ["CAR", "BUS", "TRUCK", "MOTORCYCLE", "BICYCLE", "PEDESTRIAN"]
HEIGHT_OF_TYPE = [1.5, 3.2, 3.5, 1.5, 1.7, 1.7]
# V2X-Seq's own names: type VEHICLE/BICYCLE/PEDESTRIAN refined by sub_type.
_TYPE_OF_NAME = {
    "CAR": AGENT_CAR, "VAN": AGENT_CAR, "VEHICLE": AGENT_CAR, "BUS": AGENT_BUS,
    "TRUCK": AGENT_TRUCK, "MOTORCYCLIST": AGENT_MOTORCYCLE, "MOTORCYCLE": AGENT_MOTORCYCLE,
    "TRICYCLIST": AGENT_MOTORCYCLE, "BICYCLE": AGENT_BICYCLE, "CYCLIST": AGENT_BICYCLE,
    "PEDESTRIAN": AGENT_PEDESTRIAN,
}
_DIRECTION_OF_NAME = {name: i for i, name in enumerate(MOVE_NAMES)}
_DIRECTION_OF_NAME.update({"NONE": 0, "STRAIGHT": 1, "FORWARD": 1, "U_TURN": 4})

DT = 0.1
MAX_ABS_COORD_M = 1e5
MAX_SPEED_MPS = 100.0
MAX_SIZE_M = 30.0


class LoadError(ValueError):
    """The file cannot be used at all (or strict mode met a bad row)."""


@dataclass
class RowError:
    file: str
    line: int
    cause: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.cause}: {self.message}"


@dataclass
class LoadReport:
    errors: List[RowError] = field(default_factory=list)
    counts: Counter = field(default_factory=Counter)
    rows_read: int = 0
    rows_used: int = 0
    strict: bool = False

    def add(self, file: str, line: int, cause: str, message: str) -> None:
        err = RowError(file, line, cause, message)
        self.errors.append(err)
        self.counts[cause] += 1
        if self.strict:
            raise LoadError(str(err))


def _type_of(type_name: str, sub_type: str) -> Optional[int]:
    sub, typ = sub_type.strip().upper(), type_name.strip().upper()
    if sub in _TYPE_OF_NAME:
        return _TYPE_OF_NAME[sub]
    return _TYPE_OF_NAME.get(typ)


# ----------------------------------------------------------------------------- writers

def write_tracks(scene: Scene, path: Path, city: str = "SUMO") -> None:
    lines = [",".join(TRACK_COLUMNS)]
    iid = scene.intersection_id
    for k in range(scene.num_steps):
        ts = f"{scene.timestamps[k]:.1f}"
        for a in np.flatnonzero(scene.valid[:, k]):
            x, y, th, vx, vy, length, width = scene.states[a, k]
            t = int(scene.agent_types[a])
            lines.append(f"{city},{ts},{scene.agent_ids[a]},{AGENT_TYPE_NAMES[t]},"
                         f"{SUB_TYPE_NAMES[t]},OTHERS,{x:.3f},{y:.3f},0.000,{length:.3f},"
                         f"{width:.3f},{HEIGHT_OF_TYPE[t]:.3f},{th:.4f},{vx:.3f},{vy:.3f},{iid}")
    Path(path).write_text("\n".join(lines) + "\n")


def write_lights(scene: Scene, path: Path, city: str = "SUMO") -> None:
    lines = [",".join(LIGHT_COLUMNS)]
    for k in range(scene.num_steps):
        ts = f"{scene.timestamps[k]:.1f}"
        for h in range(scene.light_positions.shape[0]):
            x, y = scene.light_positions[h]
            cells = []
            for slot in range(3):
                cells.append(LIGHT_COLOR_NAMES[scene.light_colors[k, h, slot]])
                cells.append(f"{scene.light_remaining[k, h, slot]:.1f}")
            lines.append(f"{city},{ts},{x:.3f},{y:.3f},{MOVE_NAMES[scene.light_directions[h]]},"
                         f"{scene.light_lane_ids[h]},{','.join(cells)},{scene.intersection_id}")
    Path(path).write_text("\n".join(lines) + "\n")


# ----------------------------------------------------------------------------- loaders

def _read_rows(path: Path, columns: List[str]):
    """Yields (line number, dict row or None if the field count is wrong, raw)."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise LoadError(f"{path}:1: empty file, expected header {','.join(columns)}")
        missing = [c for c in columns if c not in header]
        if missing:
            raise LoadError(f"{path}:1: missing column(s) {', '.join(missing)}")
        index = {c: header.index(c) for c in columns}
        for cells in reader:
            line = reader.line_num
            if not cells or all(not c.strip() for c in cells):
                continue
            if len(cells) != len(header):
                yield line, None, cells
                continue
            yield line, {c: cells[i] for c, i in index.items()}, cells


def _floats(row: Dict[str, str], names: List[str]) -> Tuple[Optional[List[float]], str]:
    values = []
    for n in names:
        try:
            values.append(float(row[n]))
        except ValueError:
            return None, f"{n}={row[n]!r} is not a number"
    return values, ""


@dataclass
class _Grid:
    t0: float

    def index(self, ts: float) -> Optional[int]:
        k = round((ts - self.t0) / DT)
        return k if abs(ts - (self.t0 + k * DT)) < 1e-3 else None


def load_tracks(path: Path, report: Optional[LoadReport] = None, t0: Optional[float] = None,
                n_steps: Optional[int] = None):
    """Parses a tracks CSV; returns (t0, {track id: {k: row}}, {id: type}, intersection, city).
    The 10 Hz grid starts at the first row, or at t0 and spans n_steps when given
    (rows outside it are reported and skipped)."""
    report = report if report is not None else LoadReport()
    name = str(path)
    numeric = ["timestamp", "x", "y", "length", "width", "theta", "v_x", "v_y"]
    tracks: Dict[int, Dict[int, List[float]]] = {}
    types: Dict[int, int] = {}
    seen_ids: Dict[int, int] = {}  # id -> first line, to notice lost tracks
    last_k: Dict[int, int] = {}
    grid: Optional[_Grid] = None if t0 is None else _Grid(t0)
    intersection, city = "", ""
    for line, row, raw in _read_rows(Path(path), TRACK_COLUMNS):
        report.rows_read += 1
        if row is None:
            report.add(name, line, "malformed row", f"{len(raw)} fields, expected {len(TRACK_COLUMNS)}")
            continue
        try:
            tid = int(float(row["id"]))
        except ValueError:
            report.add(name, line, "bad number", f"id={row['id']!r} is not a number")
            continue
        seen_ids.setdefault(tid, line)
        values, why = _floats(row, numeric)
        if values is None:
            report.add(name, line, "bad number", why)
            continue
        ts, x, y, length, width, theta, vx, vy = values
        if not all(math.isfinite(v) for v in values):
            report.add(name, line, "non-finite value", f"NaN or infinity in track {tid}")
            continue
        if abs(x) > MAX_ABS_COORD_M or abs(y) > MAX_ABS_COORD_M:
            report.add(name, line, "absurd value", f"position ({x}, {y}) of track {tid}")
            continue
        if math.hypot(vx, vy) > MAX_SPEED_MPS:
            report.add(name, line, "absurd value", f"speed {math.hypot(vx, vy):.1f} m/s of track {tid}")
            continue
        if not (0 < length <= MAX_SIZE_M and 0 < width <= MAX_SIZE_M):
            report.add(name, line, "absurd value", f"size {length} x {width} m of track {tid}")
            continue
        agent_type = _type_of(row["type"], row["sub_type"])
        if agent_type is None:
            report.add(name, line, "unknown type", f"type {row['type']!r} sub_type {row['sub_type']!r}")
            continue
        if grid is None:
            grid = _Grid(ts)
        if not intersection:
            intersection, city = row["intersect_id"].strip(), row["city"].strip()
        k = grid.index(ts)
        if k is None or k < 0 or (n_steps is not None and k >= n_steps):
            report.add(name, line, "off-grid timestamp", f"{ts} is not on the 10 Hz grid from {grid.t0}")
            continue
        if tid in last_k and k <= last_k[tid]:
            cause = "duplicate id in frame" if k == last_k[tid] else "non-monotonic timestamp"
            report.add(name, line, cause, f"track {tid} at {ts} after {grid.t0 + last_k[tid] * DT:.1f}")
            continue
        last_k[tid] = k
        types.setdefault(tid, agent_type)
        tracks.setdefault(tid, {})[k] = [x, y, theta, vx, vy, length, width]
        report.rows_used += 1
    for tid, line in seen_ids.items():
        if tid not in tracks:
            report.add(name, line, "track lost", f"every row of track {tid} was rejected")
    if not tracks:
        raise LoadError(f"{path}: no usable track row")
    return grid.t0, tracks, types, intersection, city


def load_lights(path: Path, t0: float, n_steps: int, report: Optional[LoadReport] = None):
    """Parses a light CSV onto the grid [t0, t0 + n_steps * DT); returns
    (positions [L,2], directions [L], lane ids, colours [T,L,3], remaining [T,L,3])."""
    report = report if report is not None else LoadReport()
    name = str(path)
    grid = _Grid(t0)
    heads: Dict[Tuple[str, int], int] = {}
    positions: List[Tuple[float, float]] = []
    rows: List[Tuple[int, int, List[int], List[float]]] = []
    seen = set()
    for line, row, raw in _read_rows(Path(path), LIGHT_COLUMNS):
        report.rows_read += 1
        if row is None:
            report.add(name, line, "malformed row", f"{len(raw)} fields, expected {len(LIGHT_COLUMNS)}")
            continue
        values, why = _floats(row, ["timestamp", "x", "y", "remain_1", "remain_2", "remain_3"])
        if values is None:
            report.add(name, line, "bad number", why)
            continue
        if not all(math.isfinite(v) for v in values):
            report.add(name, line, "non-finite value", "NaN or infinity")
            continue
        ts, x, y, *remain = values
        if abs(x) > MAX_ABS_COORD_M or abs(y) > MAX_ABS_COORD_M or min(remain) < 0:
            report.add(name, line, "absurd value", f"position ({x}, {y}) or remaining {remain}")
            continue
        direction = _DIRECTION_OF_NAME.get(row["direction"].strip().upper())
        colours = [LIGHT_COLOR_NAMES.index(c) if c in LIGHT_COLOR_NAMES else -1
                   for c in (row[f"color_{i}"].strip().upper() for i in (1, 2, 3))]
        if direction is None or min(colours) < 0:
            report.add(name, line, "unknown name", f"direction {row['direction']!r} or a colour")
            continue
        k = grid.index(ts)
        if k is None or not 0 <= k < n_steps:
            report.add(name, line, "off-grid timestamp", f"{ts} is not a step of the tracks' grid")
            continue
        key = (row["lane_id"].strip(), direction)
        if key not in heads:
            heads[key] = len(heads)
            positions.append((x, y))
        h = heads[key]
        if (k, h) in seen:
            report.add(name, line, "duplicate id in frame", f"head {key} twice at {ts}")
            continue
        seen.add((k, h))
        rows.append((k, h, colours, remain))
        report.rows_used += 1
    colors = np.full((n_steps, len(heads), 3), LIGHT_UNKNOWN, dtype=np.int8)
    remaining = np.zeros((n_steps, len(heads), 3), dtype=np.float32)
    for k, h, c, r in rows:
        colors[k, h] = c
        remaining[k, h] = r
    lane_ids = [key[0] for key in heads]
    directions = np.array([key[1] for key in heads], dtype=np.int8)
    return np.array(positions, dtype=np.float32).reshape(-1, 2), directions, lane_ids, colors, remaining


def load_scene(tracks_path: Path, lights_path: Optional[Path] = None, map_path: Optional[Path] = None,
               report: Optional[LoadReport] = None, geometry: str = "v2x-seq",
               scene_id: Optional[str] = None, t0: Optional[float] = None,
               n_steps: Optional[int] = None) -> Scene:
    """One recording (ours or real V2X-Seq) as a Scene on its 10 Hz grid (from the
    first row, or fixed by t0 and n_steps)."""
    from . import mapjson
    report = report if report is not None else LoadReport()
    t0, tracks, types, intersection, _ = load_tracks(tracks_path, report, t0, n_steps)
    if n_steps is None:
        n_steps = 1 + max(max(steps) for steps in tracks.values())
    ids = sorted(tracks)
    states = np.zeros((len(ids), n_steps, STATE_DIM), dtype=np.float32)
    valid = np.zeros((len(ids), n_steps), dtype=bool)
    for a, tid in enumerate(ids):
        for k, row in tracks[tid].items():
            states[a, k] = row
            valid[a, k] = True
    if lights_path is not None:
        positions, directions, lane_ids, colors, remaining = load_lights(lights_path, t0, n_steps, report)
    else:
        positions, directions, lane_ids = np.zeros((0, 2), np.float32), np.zeros(0, np.int8), []
        colors = np.zeros((n_steps, 0, 3), np.int8)
        remaining = np.zeros((n_steps, 0, 3), np.float32)
    map_data = mapjson.load(map_path) if map_path is not None else None
    scene = Scene(scene_id=scene_id or Path(tracks_path).stem, intersection_id=intersection,
                  geometry=geometry, dt=DT, timestamps=t0 + np.arange(n_steps) * DT,
                  agent_ids=np.array(ids, dtype=np.int64),
                  agent_types=np.array([types[i] for i in ids], dtype=np.int8), states=states,
                  valid=valid, light_positions=positions, light_directions=directions,
                  light_lane_ids=lane_ids, light_colors=colors, light_remaining=remaining,
                  map=map_data)
    scene.validate()
    return scene
