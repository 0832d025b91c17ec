"""Model input frames for calibration and scoring.

- calibration.npz (the exporter's frames; static inputs rebuilt per intersection by quant.maps),
- the held-out golden scenes (raw scene -> the model package's preprocessing, with ground truth),
- any recordings folder of the sim package (more frames with ground truth, e.g. sim/sample).

A frame runs at the smallest generated model size that holds its agents (models/CMakeLists.txt:
16, 64, 128, N_max), as the runtime does, so the padding rows it sees are the deployed ones.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from i2xtraj import data, export
from i2xtraj import preprocess as pp
from i2xtraj.config import Geometry, Sizes

from . import maps

MODEL_SIZES = (16, 64, 128)  # generated besides N_max (models/CMakeLists.txt I2X_MODEL_SMALLER_SIZES)
F32 = np.float32


@dataclass
class Frame:
    ref: str  # where it comes from (scene window @ now)
    intersection_id: str
    agents: int  # rows present
    size: int  # the generated model size it runs at
    inputs: Dict[str, np.ndarray]  # graph inputs at `size` rows
    target: Optional[np.ndarray] = None  # [agents, T_f, 2] map frame, when ground truth is known
    scored: Optional[np.ndarray] = None  # [agents] agents scored by the metrics


def model_size(rows: int, n_max: int) -> int:
    for n in MODEL_SIZES:
        if rows <= n < n_max:
            return n
    return n_max


def _fit_rows(a: np.ndarray, size: int) -> np.ndarray:
    out = np.zeros((size,) + a.shape[1:], a.dtype)
    out[: min(size, a.shape[0])] = a[:size]
    return out


def _frame_inputs(per_frame: Dict[str, np.ndarray], static: Dict[str, np.ndarray], size: int):
    out = {}
    for name in pp.GRAPH_INPUTS:
        v = static[name] if name in static else per_frame[name]
        out[name] = _fit_rows(v, size) if name in export.ROW_TENSORS else v
    return out


def intersection_of(ref: str) -> str:
    """'t_junction_1_peak_r0@230@49' -> 't_junction_1' (recording names: GEOMETRY_VARIANT_DEMAND_rR)."""
    name = ref.split("@")[0].removeprefix("sample_").removeprefix("demo_")
    parts = name.split("_")
    return "_".join(parts[:-2])


# float16 storage of a pose ~100 m out is ~5 cm: 0.02 (distance / 10 m, cos, sin) is well above that
# noise and far below any wrong map (errors of 0.2 to 20 seen with the wrong sim revision).
LANE_EDGE_TOL = 0.02
BEARING_MIN_DIST_M = 3.0  # float16 pose noise <= 3 cm: bearing noise <= 0.01 beyond


def calibration_frames(path: Path, n_max: int, resolver: maps.Resolver, tol: float = LANE_EDGE_TOL,
                       pick: Optional[List[int]] = None) -> tuple[List[Frame], Dict[str, dict]]:
    """The exporter's calibration set, float16/int16 cast back to the card's float32/int64, with
    each intersection's static inputs rebuilt (maps.Resolver) and checked against the frames' own
    lane edges. Returns the frames and, per intersection, the sim revision and the worst error.
    pick: only these frame indices."""
    z = np.load(path)
    rows = z["rows"]
    starts = np.concatenate([[0], np.cumsum(rows)])
    per_frame = []
    for f, ref in enumerate(z["refs"]):
        if pick is not None and f not in pick:
            continue
        per = {}
        for name in pp.GRAPH_INPUTS_FRAME:
            a = z[name]
            a = a[starts[f]:starts[f + 1]] if name in export.ROW_TENSORS else a[f]
            per[name] = a.astype(F32) if a.dtype == np.float16 else a.astype(np.int64)
        per_frame.append((str(ref), int(rows[f]), per))
    by_inter: Dict[str, list] = {}
    for item in per_frame:
        by_inter.setdefault(intersection_of(item[0]), []).append(item)
    provenance, static = {}, {}
    for inter, items in sorted(by_inter.items()):
        rev, mt, err = resolver.resolve(inter, lambda m: max(lane_edge_error(m, per, n) for _, n, per in items), tol)
        static[inter] = maps.static_inputs(mt)
        provenance[inter] = {"sim_revision": rev, "frames": len(items), "worst_lane_edge_error": err}
    frames = []
    for ref, n, per in per_frame:
        inter = intersection_of(ref)
        size = model_size(n, n_max)
        frames.append(Frame(ref, inter, n, size, _frame_inputs(per, static[inter], size)))
    return frames, provenance


def lane_edge_error(mt, per: Dict[str, np.ndarray], n: int) -> float:
    """Worst error of a frame's lane edges recomputed from the map `mt` and the frame's own agent
    poses (distance, bearing and relative heading features)."""
    if n == 0:
        return 0.0
    pose = per["agent_pose"][:n]
    idx, mask = per["lane_index"][:n], per["lane_edge_mask"][:n]
    head = np.arctan2(pose[:, 3], pose[:, 2])
    edge = pp.polar_edges(pose[:, None, :2], head[:, None], mt.segment_center[idx], mt.segment_heading[idx],
                          0.0, Geometry()) * mask[..., None]
    err = np.abs(edge[..., :5] - per["lane_edge"][:n, :, :5])
    # The bearing of a lane centre within metres of the agent is float16 noise of the pose.
    near = edge[..., 0] * Geometry().dist_scale_m < BEARING_MIN_DIST_M
    err[..., 1:3] = np.where(near[..., None], 0.0, err[..., 1:3])
    return float(err.max())


def _scene_frame(scene, map_t, sizes: Sizes, geo: Geometry, now: int, ref: str) -> Frame:
    frame = pp.build_frame(scene, map_t, sizes, geo, now=now)
    rows = int(frame["meta_exists"].sum())
    per = {k: v for k, v in data.graph_inputs(frame, map_t.inputs).items()}
    size = model_size(rows, sizes.n_max)
    inputs = {n: (_fit_rows(v, size) if n in export.ROW_TENSORS else v) for n, v in per.items()}
    scored = ((frame["meta_exists"] > 0) & (frame["target_mask"].min(axis=1) > 0))[:rows]
    return Frame(ref, scene.intersection_id, rows, size, inputs, frame["target_map"][:rows], scored)


def golden_frames(folder: Path) -> List[Frame]:
    """The exporter's held-out golden scenes, with their ground-truth futures."""
    sizes, geo = Sizes(), Geometry()
    frames = []
    for info in json.loads((folder.parent / "model_card.json").read_text())["golden"]["scenes"]:
        scene = export.read_scene(folder / info["folder"])
        map_t = pp.build_map(scene, sizes, geo)
        frames.append(_scene_frame(scene, map_t, sizes, geo, info["now_step"], info["scene_id"]))
    return frames


def recording_frames(root: Path, stride: int, limit: Optional[int] = None) -> List[Frame]:
    """Every future-complete window of every recording under root (a sim dataset folder), now
    steps `stride` apart, with ground truth: the model package's data pipeline."""
    from i2xsim import recording  # sim/ is on sys.path through i2xtraj.scene_types

    sizes, geo = Sizes(), Geometry()
    cache = data.MapCache(sizes, geo, rasters=False)
    frames = []
    for rec_dir in sorted(p for p in (root / "recordings").iterdir() if p.is_dir()):
        scene = recording.load(rec_dir)
        map_t, _ = cache.get(scene)
        for now in data.now_steps(scene, sizes, stride=stride):
            if scene.valid[:, now].any():
                frames.append(_scene_frame(scene, map_t, sizes, geo, now, f"{rec_dir.name}@{now}"))
    return frames[:limit] if limit else frames
