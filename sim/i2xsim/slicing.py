"""Scene windows (history + future steps) cut from a recording, and the
splits: whole intersections held out for test, and within the training
intersections held-out time ranges for val and test_time."""
from __future__ import annotations

from dataclasses import replace
from typing import Dict, Iterable, List, Tuple

import numpy as np

from .scene import Scene

# (history, future) steps at 10 Hz: the model's 5 s + 5 s, and SinD-style tasks.
TASKS = {"50+50": (50, 50), "12+12": (12, 12), "12+18": (12, 18)}


def window(scene: Scene, start: int, history: int, future: int, suffix: str = "") -> Scene:
    """Steps [start, start + history + future); keeps the agents present at "now"
    (step history - 1 of the window), so every agent has a state to predict from."""
    stop = start + history + future
    if start < 0 or stop > scene.num_steps:
        raise ValueError(f"scene {scene.scene_id}: window {start}..{stop} outside 0..{scene.num_steps}")
    keep = np.flatnonzero(scene.valid[:, start + history - 1])
    return replace(
        scene, scene_id=f"{scene.scene_id}@{start}{suffix}",
        timestamps=scene.timestamps[start:stop].copy(), agent_ids=scene.agent_ids[keep].copy(),
        agent_types=scene.agent_types[keep].copy(), states=scene.states[keep, start:stop].copy(),
        valid=scene.valid[keep, start:stop].copy(),
        light_colors=scene.light_colors[start:stop].copy(),
        light_remaining=scene.light_remaining[start:stop].copy(),
        recorded_velocity=None if scene.recorded_velocity is None
        else scene.recorded_velocity[keep, start:stop].copy(),
        history_steps=history, future_steps=future)


def window_starts(num_steps: int, history: int, future: int, stride: int,
                  first: int = 0, last: int | None = None) -> List[int]:
    """Starts of windows lying wholly inside steps [first, last)."""
    last = num_steps if last is None else last
    return list(range(first, last - history - future + 1, stride))


def windows(scene: Scene, history: int, future: int, stride: int) -> Iterable[Scene]:
    for start in window_starts(scene.num_steps, history, future, stride):
        yield window(scene, start, history, future)


def split_windows(recordings: List[Dict], held_out: Iterable[str], task: str, stride: int,
                  val_fraction: float = 0.15,
                  test_time_fraction: float = 0.15) -> Dict[str, List[Tuple[str, int]]]:
    """recordings: dicts with 'name', 'intersection_id', 'num_steps'.
    - test: every window of a held-out intersection (a site never seen in training);
    - on the other intersections each recording's steps are cut in time: train
      first, then val (val_fraction), then test_time (test_time_fraction, a time
      range never seen in training); no window straddles a cut."""
    history, future = TASKS[task]
    held = set(held_out)
    splits: Dict[str, List[Tuple[str, int]]] = {"train": [], "val": [], "test": [], "test_time": []}
    for rec in recordings:
        n, name = rec["num_steps"], rec["name"]
        if rec["intersection_id"] in held:
            splits["test"] += [(name, s) for s in window_starts(n, history, future, stride)]
            continue
        cut_val = int(round(n * (1.0 - val_fraction - test_time_fraction)))
        cut_test = int(round(n * (1.0 - test_time_fraction)))
        for part, first, last in (("train", 0, cut_val), ("val", cut_val, cut_test),
                                  ("test_time", cut_test, n)):
            splits[part] += [(name, s) for s in window_starts(n, history, future, stride, first, last)]
    return splits
