"""Where scenes come from: the sim package's loaders, or hand-made scenes.

A data spec is either a dataset folder of sim/i2xsim/build_dataset.py (V2X-Seq
CSV, map JSON, signal log per recording; splits.json holds whole intersections
out for test), read by i2xsim.dataset, or
"synthetic:N" for N hand-made cross scenes (tests only), or one real recording
("sind:DIR:12+12", "vtp:FILE:8+12[:METRES_PER_PX]") split by time
(`train_fraction`, splits train, test, all). An unknown split is an error.
"""
from __future__ import annotations

import importlib
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import List, Optional, Sequence

import numpy as np

from . import scene_types as st
from . import synthetic


@dataclass
class Split:
    name: str
    scenes: List[st.Scene]
    # A real recording's loader report: rows read and used, rejected rows per cause
    # (a missing map counts as "missing map"); None for simulated or synthetic data.
    load_report: Optional[dict] = None


SYNTHETIC_SPLITS = ("train", "val", "test")
REAL_SPLITS = ("train", "test", "all")
TRAIN_FRACTION = 0.7  # real recordings: by default the first 70 % of time trains, the rest tests
VTP_FRAME_STEP = 9  # D2-TPred's protocol: every 9th video frame (0.3 s)


@dataclass(frozen=True)
class LoaderSpec:
    """What a data spec loads, stored in the checkpoint and checked at evaluation:
    a model trained on one loader, scale, velocity rule or task must not be scored
    on another without a word."""

    kind: str  # "sim", "synthetic", "sind", "vtp"
    path: str
    history: int = 0  # real recordings: window steps (the model's T_h, T_f)
    future: int = 0
    metres_per_px: float = 1.0  # VTP-TL: the scale of the positions (1 = pixels)
    velocity: str = "causal"  # real recordings: backward differences (real.causal_velocity)
    frame_step: int = 1
    map: str = ""  # SinD: the Lanelet2 map given by --map ("" = the parent folder's)

    def to_dict(self) -> dict:
        return asdict(self)


def parse_spec(spec: str, map_path: str = "") -> LoaderSpec:
    """sind:RECORDING_DIR[:H+F], vtp:TRACK_FILE[:H+F[:METRES_PER_PX]], synthetic:N, or a dataset folder."""
    if spec.startswith("synthetic:"):
        return LoaderSpec("synthetic", spec.split(":", 1)[1])
    if not spec.startswith(("sind:", "vtp:")):
        return LoaderSpec("sim", str(spec))
    kind, rest = spec.split(":", 1)
    parts = rest.split(":")
    task = parts[1] if len(parts) > 1 and parts[1] else "12+12"
    try:
        history, future = (int(v) for v in task.split("+"))
        scale = float(parts[2]) if kind == "vtp" and len(parts) > 2 else 1.0
    except ValueError as err:
        raise ValueError(f"data {spec}: expected {kind}:PATH:H+F{'[:METRES_PER_PX]' if kind == 'vtp' else ''}") from err
    if history < 2 or future < 1 or not (scale > 0 and math.isfinite(scale)):
        raise ValueError(f"data {spec}: history {history}, future {future}, scale {scale} out of range")
    if map_path and kind != "sind":
        raise ValueError(f"data {spec}: --map is for SinD recordings only")
    return LoaderSpec(kind, parts[0], history, future, scale, "causal",
                      VTP_FRAME_STEP if kind == "vtp" else 1, str(map_path or ""))


def check_split(spec: LoaderSpec, split: str, splits: Sequence[str]) -> None:
    if split not in splits:
        raise ValueError(f"data {spec.path}: unknown split {split!r}; expected one of {', '.join(splits)}")


def _synthetic(spec: str, split: str) -> Split:
    n = int(spec.split(":", 1)[1])
    check_split(parse_spec(spec), split, SYNTHETIC_SPLITS)
    base = {"train": 0, "val": 10_000, "test": 20_000}[split]
    count = n if split == "train" else max(2, n // 4)
    return Split(split, [synthetic.cross_scene(base + i, scene_id=f"{split}-{i}") for i in range(count)])


def load_recording(spec: LoaderSpec):
    """The whole recording a real spec names, and its loader report (as a dict)."""
    real = importlib.import_module("i2xsim.real")
    v2xseq = importlib.import_module("i2xsim.v2xseq")
    report = v2xseq.LoadReport()
    path = Path(spec.path)
    if not path.exists():
        raise ValueError(f"data {spec.kind}:{spec.path}: no such {'folder' if spec.kind == 'sind' else 'file'}")
    try:
        if spec.kind == "sind":
            scene = real.load_sind(path, report, osm_path=Path(spec.map) if spec.map else None,
                                   velocity=spec.velocity)
        else:
            scene = real.load_vtp_tl(path, report, metres_per_px=spec.metres_per_px, frame_step=spec.frame_step)
    except v2xseq.LoadError as err:
        raise ValueError(str(err)) from err
    summary = {"rows_read": report.rows_read, "rows_used": report.rows_used,
               "rejected": dict(sorted(report.counts.items())), "map": scene.map is not None}
    return scene, summary


def scene_cycle_s(scene: st.Scene) -> float:
    """The longest signal cycle a scene shows (s): the time between two onsets of the same
    colour at one head, or the three known durations ahead (remaining + next two); 0 if none."""
    best = 0.0
    colors, remain = scene.light_colors, scene.light_remaining
    for l in range(colors.shape[1]):
        c = colors[:, l, 0]
        onsets = np.flatnonzero(c[1:] != c[:-1]) + 1
        for colour in np.unique(c[onsets]) if onsets.size else []:
            if colour == st.LIGHT_UNKNOWN:
                continue
            at = onsets[c[onsets] == colour]
            if at.size > 1:
                best = max(best, float(np.max(np.diff(at))) * scene.dt)
        r = remain[:, l]
        known = np.all(r >= 0, axis=1) & np.all(colors[:, l] != st.LIGHT_UNKNOWN, axis=1)
        if known.any():
            best = max(best, float(np.max(r[known].sum(axis=1))))
    return best


def longest_cycle_s(spec: str, split: Split) -> float:
    """The longest signal cycle of the data (s), for T_Omega: a dataset folder's recordings
    (dataset.json cycle_s), a real recording's whole length, or the scenes themselves."""
    if split.load_report is not None:
        return float(split.load_report.get("longest_cycle_s", 0.0))
    meta = Path(spec) / "dataset.json"
    if not spec.startswith("synthetic:") and meta.exists():
        cycles = [float(r.get("cycle_s") or 0) for r in json.loads(meta.read_text()).get("recordings", [])]
        if any(cycles):
            return max(cycles)
    return max([scene_cycle_s(sc) for sc in split.scenes] or [0.0])


def real_steps(num_steps: int, split: str, train_fraction: float) -> tuple:
    """The recording's steps [first, last) a split covers."""
    boundary = int(num_steps * train_fraction)
    return {"train": (0, boundary), "test": (boundary, num_steps), "all": (0, num_steps)}[split]


def _real(spec: LoaderSpec, split: str, train_fraction: float, window_step: int = 0) -> Split:
    """One real recording cut into windows every second, split by time (no window
    straddles the boundary): train = the first train_fraction of the steps, test =
    the rest, all = every window. VTP-TL keeps every 9th video frame (D2-TPred's protocol)."""
    check_split(spec, split, REAL_SPLITS)
    if not 0.0 <= train_fraction <= 1.0:
        raise ValueError(f"--train-fraction {train_fraction}: expected a value in [0, 1]")
    slicing = importlib.import_module("i2xsim.slicing")
    scene, summary = load_recording(spec)
    stride = window_step if window_step > 0 else max(1, int(round(1.0 / scene.dt)))  # default: one a second
    first, last = real_steps(scene.num_steps, split, train_fraction)
    starts = slicing.window_starts(scene.num_steps, spec.history, spec.future, stride, first, last)
    windows = [slicing.window(scene, s, spec.history, spec.future) for s in starts]
    summary = {**summary, "steps": [first, last], "recording_steps": scene.num_steps,
               "train_fraction": train_fraction, "longest_cycle_s": scene_cycle_s(scene)}
    if summary["rejected"]:
        print(f"i2xtraj: {spec.kind}:{spec.path}: {summary['rows_read'] - summary['rows_used']} input row(s) not used; "
              f"reported per cause: {summary['rejected']}", file=sys.stderr)
    return Split(split, [w for w in windows if w.num_agents > 0], summary)


def split_size(spec: str, split: str, task: str = "50+50", train_fraction: float = TRAIN_FRACTION,
               map_path: str = "") -> int:
    """Windows in a split without cutting them (a dataset folder's splits.json)."""
    if spec.startswith(("synthetic:", "sind:", "vtp:")):
        return len(load_split(spec, split, task, train_fraction=train_fraction, map_path=map_path).scenes)
    return len(_sim_entries(Path(spec), split, task))


def _sim_entries(root: Path, split: str, task: str):
    """A dataset folder's windows of a split ("all": every split of splits.json in turn)."""
    sim_dataset = importlib.import_module("i2xsim.dataset")
    if not (root / "splits.json").exists():
        raise ValueError(f"data {root}: no splits.json")
    names = list(json.loads((root / "splits.json").read_text())["tasks"][task])
    check_split(LoaderSpec("sim", str(root)), split, names + ["all"])
    if split == "all":
        return [e for name in names for e in sim_dataset.split_entries(root, name, task)]
    return sim_dataset.split_entries(root, split, task)


def _sim_windows(root: Path, split: str, task: str, every: int):
    """Every `every`-th window of a split, in splits.json order (i2xsim.dataset.load_split
    cuts them all; cutting only the kept ones is what makes a strided read fast)."""
    recording = importlib.import_module("i2xsim.recording")
    slicing = importlib.import_module("i2xsim.slicing")
    history, future = slicing.TASKS[task]
    loaded: dict = {}
    for name, start in _sim_entries(root, split, task)[::max(every, 1)]:
        if name not in loaded:
            loaded.clear()  # entries come recording by recording
            loaded[name] = recording.load(root / "recordings" / name)
        yield slicing.window(loaded[name], start, history, future)


def load_split(spec: str, split: str, task: str = "50+50", every: int = 1,
               train_fraction: float = TRAIN_FRACTION, map_path: str = "", window_step: int = 0) -> Split:
    """every: keep the split's every N-th window (the same ones as slicing the full list);
    train_fraction, map_path, window_step (steps between window starts, 0 = one a second):
    real recordings only (see _real, parse_spec)."""
    if spec.startswith("synthetic:"):
        sp = _synthetic(spec, split)
        return Split(split, sp.scenes[:: max(every, 1)])
    if spec.startswith(("sind:", "vtp:")):
        sp = _real(parse_spec(spec, map_path), split, train_fraction, window_step)
        return Split(split, sp.scenes[:: max(every, 1)], sp.load_report)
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


def load_training(specs: Sequence[str], every: int = 1, train_fraction: float = TRAIN_FRACTION,
                  map_path: str = "", window_step: int = 0) -> Split:
    """The training split of one or several data specs, concatenated in the order given. Several
    must be of one kind and time step (their windows go through one model); --map names one
    recording's map, so it goes with one spec only. The load report of several real recordings
    lists each one's and carries the longest signal cycle of all."""
    specs = [str(s) for s in specs]
    if not specs:
        raise ValueError("no --data given")
    if len(specs) == 1:
        return load_split(specs[0], "train", every=every, train_fraction=train_fraction, map_path=map_path,
                          window_step=window_step)
    if map_path:
        raise ValueError("--map names one recording's map; give it with a single --data")
    kinds = {parse_spec(s).kind for s in specs}
    if len(kinds) > 1:
        raise ValueError(f"--data {', '.join(specs)}: one kind of data per run, got {', '.join(sorted(kinds))}")
    parts = [load_split(s, "train", every=every, train_fraction=train_fraction, window_step=window_step)
             for s in specs]
    dts = {round(float(sc.dt), 6) for p in parts for sc in p.scenes}
    if len(dts) > 1:
        raise ValueError(f"--data {', '.join(specs)}: time steps differ ({', '.join(map(str, sorted(dts)))} s)")
    scenes = [sc for p in parts for sc in p.scenes]
    report = None
    if all(p.load_report is not None for p in parts):
        report = {"recordings": [{"data": s, **p.load_report} for s, p in zip(specs, parts)],
                  "longest_cycle_s": max(float(p.load_report.get("longest_cycle_s", 0.0)) for p in parts),
                  "train_fraction": train_fraction}
    return Split("train", scenes, report)
