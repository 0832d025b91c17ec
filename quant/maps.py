"""Static inputs (the map stage) of an intersection of the SUMO dataset, without its traffic.

calibration.npz holds only the per-cycle inputs; each frame's static inputs come from its
window's intersection (`refs`). The training dataset (sim/out/dataset) is not committed, but its
intersections are deterministic in (geometry, variant, seed) and in the sim revision that built
it: the network is rebuilt by netconvert exactly as sim/i2xsim/simulate.run does (quant/sim_map.py),
the map goes through the recording's JSON writer and reader, and the signal heads are rounded as
traffic_lights.csv rounds them. No traffic is simulated.

Which revision built the dataset is not recorded anywhere, so `Resolver` finds it: the checkout's
sim first, then each older revision that changed the map code (git log, newest first), the first
whose map reproduces the frames' own lane edges to float16 noise (frames.lane_edge_error) wins.
The committed model's dataset predates the slip roads and bicycle lanes (sim adb35ff).
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import io
import tarfile
from pathlib import Path
from typing import Callable, Dict, List, Optional

import numpy as np

from i2xtraj import preprocess as pp
from i2xtraj import scene_types as st  # puts the checkout's sim/ on sys.path
from i2xtraj.config import Geometry, Sizes

from i2xsim import mapjson  # noqa: E402  (after scene_types)

DATASET_SEED = 1  # the model card's training data: build_dataset --seed 1
REPO = Path(__file__).resolve().parents[1]
MAP_CODE = ["sim/i2xsim/network.py", "sim/i2xsim/intersections.py", "sim/i2xsim/mapjson.py"]
WORKTREE = "worktree"  # the checkout's own sim/


def split_intersection_id(intersection_id: str) -> tuple[str, int]:
    """'t_junction_1' -> ('t_junction', 1)."""
    geometry, _, variant = intersection_id.rpartition("_")
    if not geometry or not variant.isdigit():
        raise ValueError(f"intersection id {intersection_id!r} is not GEOMETRY_VARIANT")
    return geometry, int(variant)


def sim_revisions() -> List[str]:
    """The checkout's sim, then every commit that changed the map code, newest first."""
    try:
        out = subprocess.run(["git", "-C", str(REPO), "log", "--format=%h", "--", *MAP_CODE], check=True,
                             capture_output=True, text=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        out = []  # not a git checkout: only the files at hand
    return [WORKTREE] + out


def _map_code_hash() -> str:
    h = hashlib.sha256()
    for rel in MAP_CODE + ["quant/sim_map.py"]:
        h.update((REPO / rel).read_bytes())
    return h.hexdigest()[:16]


class Resolver:
    """Map JSON + heads per (revision, intersection), built once into cache_dir."""

    def __init__(self, cache_dir: Path, seed: int = DATASET_SEED):
        self.cache_dir, self.seed = Path(cache_dir), seed

    def _sim_tree(self, rev: str) -> Path:
        if rev == WORKTREE:
            return REPO / "sim"
        tree = self.cache_dir / "src" / rev
        if not (tree / "sim" / "i2xsim").is_dir():
            archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, "sim/i2xsim"], check=True,
                                     capture_output=True).stdout
            with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
                tar.extractall(tree)
        return tree / "sim"

    def map_files(self, rev: str, intersection_id: str) -> Path:
        folder = f"{WORKTREE}-{_map_code_hash()}" if rev == WORKTREE else rev  # the checkout's sim may change
        out = self.cache_dir / folder / f"{intersection_id}_s{self.seed}.json"
        if not out.exists():
            out.parent.mkdir(parents=True, exist_ok=True)
            geometry, variant = split_intersection_id(intersection_id)
            env = dict(os.environ, PYTHONPATH=str(self._sim_tree(rev)))
            subprocess.run([sys.executable, str(Path(__file__).with_name("sim_map.py")), geometry, str(variant),
                            str(self.seed), str(out)], check=True, capture_output=True, text=True, env=env)
        return out

    def _last_resolved(self) -> Dict[str, str]:
        path = self.cache_dir / "resolved.json"
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return {}

    def _remember(self, intersection_id: str, rev: str) -> None:
        seen = self._last_resolved()
        seen[intersection_id] = rev
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        (self.cache_dir / "resolved.json").write_text(json.dumps(seen, indent=1, sort_keys=True))

    def map_tensors(self, rev: str, intersection_id: str) -> pp.MapTensors:
        return pp.build_map(map_only_scene(self.map_files(rev, intersection_id), intersection_id),
                            Sizes(), Geometry())

    def resolve(self, intersection_id: str, error_of: Callable[[pp.MapTensors], float], tol: float,
                revisions: Optional[List[str]] = None) -> tuple[str, pp.MapTensors, float]:
        """The first revision whose map gives error_of(map) <= tol."""
        tried = []
        revisions = list(revisions or sim_revisions())
        last = self._last_resolved().get(intersection_id)
        if last in revisions:  # the revision that matched last time first (still checked)
            revisions.remove(last)
            revisions.insert(0, last)
        for rev in revisions:
            mt = self.map_tensors(rev, intersection_id)
            err = error_of(mt)
            if err <= tol:
                self._remember(intersection_id, rev)
                return rev, mt, err
            tried.append(f"{rev}: {err:.3g}")
        raise ValueError(f"intersection {intersection_id}: no sim revision rebuilds the map the calibration "
                         f"frames were made with (worst lane-edge error per revision, tolerance {tol}: "
                         f"{', '.join(tried)})")


def map_only_scene(map_path: Path, intersection_id: str) -> st.Scene:
    """A scene with the intersection's map and signal heads and no agent (the map stage's input)."""
    heads = json.loads(Path(f"{map_path}.heads.json").read_text())
    # traffic_lights.csv keeps millimetres (sim/i2xsim/v2xseq.write_lights).
    positions = np.array([[float(f"{h['position'][0]:.3f}"), float(f"{h['position'][1]:.3f}")] for h in heads],
                         np.float32).reshape(-1, 2)
    n = len(heads)
    geometry, _ = split_intersection_id(intersection_id)
    return st.Scene(scene_id=f"{intersection_id}_map", intersection_id=intersection_id, geometry=geometry, dt=0.1,
                    timestamps=np.zeros(1), agent_ids=np.zeros(0, np.int64), agent_types=np.zeros(0, np.int8),
                    states=np.zeros((0, 1, st.STATE_DIM), np.float32), valid=np.zeros((0, 1), bool),
                    light_positions=positions, light_directions=np.array([h["direction"] for h in heads], np.int8),
                    light_lane_ids=[h["lane_id"] for h in heads], light_colors=np.zeros((1, n, 3), np.int8),
                    light_remaining=np.zeros((1, n, 3), np.float32), map=mapjson.load(map_path))


def static_inputs(mt: pp.MapTensors) -> Dict[str, np.ndarray]:
    return {n: mt.inputs[n] for n in pp.GRAPH_INPUTS_STATIC}
