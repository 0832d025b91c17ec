"""Where scenes come from: the sim package's loaders, or hand-made scenes.

A data spec is either a dataset folder of sim/i2xsim/build_dataset.py (V2X-Seq
CSV, map JSON, signal log per recording; splits.json holds whole intersections
out for test), read by i2xsim.dataset, or
"synthetic:N" for N hand-made cross scenes (tests only), or one real recording
("sind:DIR:12+12", "vtp:FILE:8+12") split by time.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import List

from . import scene_types as st
from . import synthetic


@dataclass
class Split:
    name: str
    scenes: List[st.Scene]


def _synthetic(spec: str, split: str) -> Split:
    n = int(spec.split(":", 1)[1])
    base = {"train": 0, "val": 10_000, "test": 20_000}[split]
    count = n if split == "train" else max(2, n // 4)
    return Split(split, [synthetic.cross_scene(base + i, scene_id=f"{split}-{i}") for i in range(count)])


TRAIN_FRACTION = 0.7  # real recordings: the first 70 % of time trains, the rest tests


def _real(spec: str, split: str) -> Split:
    """sind:RECORDING_DIR:H+F or vtp:TRACK_FILE:H+F[:METRES_PER_PX]: one real recording cut
    into windows every second, split by time (no window straddles the boundary).
    VTP-TL keeps every 9th video frame (D2-TPred's protocol)."""
    kind, rest = spec.split(":", 1)
    parts = rest.split(":")
    path, task = Path(parts[0]), parts[1] if len(parts) > 1 else "12+12"
    history, future = (int(v) for v in task.split("+"))
    real = importlib.import_module("i2xsim.real")
    slicing = importlib.import_module("i2xsim.slicing")
    if kind == "sind":
        scene = real.load_sind(path)
    else:
        scene = real.load_vtp_tl(path, metres_per_px=float(parts[2]) if len(parts) > 2 else 1.0, frame_step=9)
    stride = max(1, int(round(1.0 / scene.dt)))
    boundary = int(scene.num_steps * TRAIN_FRACTION)
    if split == "train":
        starts = slicing.window_starts(scene.num_steps, history, future, stride, 0, boundary)
    else:
        starts = slicing.window_starts(scene.num_steps, history, future, stride, boundary, scene.num_steps)
    windows = [slicing.window(scene, s, history, future) for s in starts]
    return Split(split, [w for w in windows if w.num_agents > 0])


def split_size(spec: str, split: str, task: str = "50+50") -> int:
    """Windows in a split without cutting them (a dataset folder's splits.json)."""
    if spec.startswith(("synthetic:", "sind:", "vtp:")):
        return len(load_split(spec, split, task).scenes)
    return len(importlib.import_module("i2xsim.dataset").split_entries(Path(spec), split, task))


def _sim_windows(root: Path, split: str, task: str, every: int):
    """Every `every`-th window of a split, in splits.json order (i2xsim.dataset.load_split
    cuts them all; cutting only the kept ones is what makes a strided read fast)."""
    sim_dataset = importlib.import_module("i2xsim.dataset")
    if every <= 1:
        yield from sim_dataset.load_split(root, split, task=task)
        return
    recording = importlib.import_module("i2xsim.recording")
    slicing = importlib.import_module("i2xsim.slicing")
    history, future = slicing.TASKS[task]
    loaded: dict = {}
    for name, start in sim_dataset.split_entries(root, split, task)[::every]:
        if name not in loaded:
            loaded.clear()  # entries come recording by recording
            loaded[name] = recording.load(root / "recordings" / name)
        yield slicing.window(loaded[name], start, history, future)


def load_split(spec: str, split: str, task: str = "50+50", every: int = 1) -> Split:
    """every: keep the split's every N-th window (the same ones as slicing the full list)."""
    if spec.startswith("synthetic:"):
        sp = _synthetic(spec, split)
        return Split(split, sp.scenes[:: max(every, 1)])
    if spec.startswith(("sind:", "vtp:")):
        sp = _real(spec, split)
        return Split(split, sp.scenes[:: max(every, 1)])
    root = Path(spec)
    if not root.exists():
        raise ValueError(f"data {spec}: no such folder")
    scenes = []
    for scene in _sim_windows(root, split, task, every):
        try:
            scene.validate()
        except ValueError as err:
            raise ValueError(f"data {spec}, split {split}: {err}") from err
        scenes.append(scene)
    return Split(split, scenes)
