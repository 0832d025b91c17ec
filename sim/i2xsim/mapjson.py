"""Map JSON in the V2X-Seq layout: a `LANE` object keyed by lane id, plus our
`INTERSECTION` object (centre, diameter D, junction polygon, crosswalks, signal
groups; bicycle crossings and slip roads where a site has them). A lane's
optional `lane_type` (VEHICLE, BIKE) is written only by maps with bicycle lanes.
Centerlines are lists of [x, y]; the loader also takes V2X-Seq's string form
"[(x, y), ...]"."""
from __future__ import annotations

import ast
import json
from pathlib import Path
from typing import Optional

import numpy as np

from .scene import MOVE_NAMES, MOVE_UNKNOWN, Lane, MapData
from .v2xseq import LoadError

_DIRECTION_OF_NAME = {name: i for i, name in enumerate(MOVE_NAMES)}
_DIRECTION_OF_NAME.update({"NONE": MOVE_UNKNOWN, "U_TURN": 4})


def to_json(map_data: MapData, intersection_id: str, extra: Optional[dict] = None) -> dict:
    lanes = {}
    for lid, lane in map_data.lanes.items():
        lanes[lid] = {
            "centerline": np.round(lane.centerline.astype(float), 3).tolist(),
            "turn_direction": MOVE_NAMES[lane.turn_direction] if lane.is_intersection else "NONE",
            "is_intersection": lane.is_intersection,
            "has_traffic_control": lane.has_traffic_control,
            "predecessors": lane.predecessors,
            "successors": lane.successors,
            "l_neighbor_id": lane.l_neighbor_id,
            "r_neighbor_id": lane.r_neighbor_id,
            "signal_group": lane.signal_group,
        }
        if lane.lane_type is not None:
            lanes[lid]["lane_type"] = lane.lane_type
    inter = {"id": intersection_id, "center": np.round(map_data.center.astype(float), 3).tolist(),
             "diameter": round(float(map_data.diameter), 3)}
    inter.update(extra or {})
    return {"LANE": lanes, "INTERSECTION": inter}


def write(map_data: MapData, path: Path, intersection_id: str, extra: Optional[dict] = None) -> None:
    Path(path).write_text(json.dumps(to_json(map_data, intersection_id, extra), separators=(",", ":")))


def _centerline(value, where: str) -> np.ndarray:
    if isinstance(value, str):
        value = ast.literal_eval(value)
    points = [ast.literal_eval(p) if isinstance(p, str) else p for p in value]
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 2 or not np.all(np.isfinite(arr)):
        raise LoadError(f"{where}: centerline is not a finite list of at least 2 points")
    return arr[:, :2].astype(np.float32)


def _lane_id(entry: dict, key: str, where: str):
    """A lane id (string or integer) or None; LoadError naming the field otherwise."""
    v = entry.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (str, int)):
        raise LoadError(f"{where}: {key} must be a lane id, got {v!r}")
    return str(v)


def _lane_ids(entry: dict, key: str, where: str) -> list:
    """A list of lane ids (absent or null: none); LoadError naming the field otherwise."""
    v = entry.get(key)
    if v is None:
        return []
    if not isinstance(v, list):
        raise LoadError(f"{where}: {key} must be a list of lane ids, got {v!r}")
    return [_lane_id({key: x}, key, where) for x in v]


def load(path: Path) -> MapData:
    """Raises LoadError naming the file and lane on a malformed map."""
    try:
        doc = json.loads(Path(path).read_text())
    except json.JSONDecodeError as e:
        raise LoadError(f"{path}:{e.lineno}: not JSON: {e.msg}")
    if "LANE" not in doc or not isinstance(doc["LANE"], dict):
        raise LoadError(f"{path}: no LANE object")
    lanes = {}
    for lid, entry in doc["LANE"].items():
        where = f"{path}: lane {lid}"
        if not isinstance(entry, dict):
            raise LoadError(f"{where}: not an object")
        if "centerline" not in entry:
            raise LoadError(f"{where}: no centerline")
        direction = _DIRECTION_OF_NAME.get(str(entry.get("turn_direction", "NONE")).upper())
        if direction is None:
            raise LoadError(f"{where}: unknown turn_direction {entry.get('turn_direction')!r}")
        lanes[str(lid)] = Lane(
            str(lid), _centerline(entry["centerline"], where), direction,
            bool(entry.get("is_intersection", False)), bool(entry.get("has_traffic_control", False)),
            _lane_ids(entry, "predecessors", where), _lane_ids(entry, "successors", where),
            _lane_id(entry, "l_neighbor_id", where), _lane_id(entry, "r_neighbor_id", where),
            entry.get("signal_group"),
            None if entry.get("lane_type") is None else str(entry["lane_type"]).upper())
    inter = doc.get("INTERSECTION", {})
    if "center" in inter:
        center = np.asarray(inter["center"], dtype=np.float32)
    else:  # a V2X-Seq map has no centre: take the middle of the intersection lanes
        pts = [ln.centerline for ln in lanes.values() if ln.is_intersection] or \
              [ln.centerline for ln in lanes.values()]
        center = np.concatenate(pts).mean(axis=0).astype(np.float32)
    if "diameter" in inter:
        diameter = float(inter["diameter"])
    else:
        pts = np.concatenate([ln.centerline for ln in lanes.values() if ln.is_intersection]
                             or [center[None]])
        diameter = float(2 * np.max(np.linalg.norm(pts - center, axis=1)))
    return MapData(lanes, center, diameter)


def load_extra(path: Path) -> dict:
    return json.loads(Path(path).read_text()).get("INTERSECTION", {})
