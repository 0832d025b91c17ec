"""Reads a built dataset (build_dataset.py) back as Scene windows."""
from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Iterator, List, Tuple

from . import recording, slicing
from .scene import Scene


def split_entries(root: Path, split: str, task: str = "50+50") -> List[Tuple[str, int]]:
    splits = json.loads((Path(root) / "splits.json").read_text())
    return [(name, int(start)) for name, start in splits["tasks"][task][split]]


def load_split(root: Path, split: str, task: str = "50+50",
               observed: bool = False) -> Iterator[Scene]:
    """Every window of a split ("train", "val" or "test"), recording by recording;
    observed=True cuts them from the perception-like tracks instead of the truth."""
    root = Path(root)
    history, future = slicing.TASKS[task]

    @lru_cache(maxsize=2)
    def load(name: str) -> Scene:
        return recording.load(root / "recordings" / name, observed=observed)

    for name, start in split_entries(root, split, task):
        yield slicing.window(load(name), start, history, future)
