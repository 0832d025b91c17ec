"""Where scenes come from: the sim package's loaders, or hand-made scenes.

A data spec is either a dataset folder of sim/i2xsim/build_dataset.py (V2X-Seq
CSV, map JSON, signal log per recording; splits.json holds whole intersections
out for test), read by i2xsim.dataset, or
"synthetic:N" for N hand-made cross scenes (tests only).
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


def load_split(spec: str, split: str, task: str = "50+50") -> Split:
    if spec.startswith("synthetic:"):
        return _synthetic(spec, split)
    root = Path(spec)
    if not root.exists():
        raise ValueError(f"data {spec}: no such folder")
    sim_dataset = importlib.import_module("i2xsim.dataset")
    scenes = []
    for scene in sim_dataset.load_split(root, split, task=task):
        try:
            scene.validate()
        except ValueError as err:
            raise ValueError(f"data {spec}, split {split}: {err}") from err
        scenes.append(scene)
    return Split(split, scenes)
