"""Builds the SUMO dataset deterministically from a seed.

  /usr/bin/python3 -m i2xsim.build_dataset --seed 1 --out sim/out/dataset
  /usr/bin/python3 -m i2xsim.build_dataset --profile sample --out sim/sample

Layout of --out: recordings/<name>/ (see recording.py), splits.json (per task
the (recording, start step) of every train/val/test window, and the held-out
intersections), dataset.json (what was built, per-geometry statistics, wall time).
Everything written depends only on the seed and the flags.
"""
from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List

import numpy as np

from . import checks, recording, simulate, slicing
from .intersections import GEOMETRIES, make_intersection


@dataclass
class Spec:
    name: str
    geometry: str
    variant: int
    demand: str
    repeat: int
    duration_s: float
    sumo_seed: int
    start_epoch: float
    observed: bool
    warmup_s: float = simulate.WARMUP_S


def plan(profile: str, seed: int, variants: int, repeats: int, duration_s: float,
         warmup_s: float = simulate.WARMUP_S, observe: bool = False) -> List[Spec]:
    specs = []
    if profile == "sample":
        # A few windows per geometry, and one 60 s recording for replay demos.
        for g in GEOMETRIES:
            specs.append(("sample", g, 0, "sparse", 0, 15.0))
        specs.append(("demo", "medium", 0, "sparse", 0, 60.0))
    else:
        for g in GEOMETRIES:
            for v in range(variants):
                for d in simulate.DEMAND:
                    for r in range(repeats):
                        specs.append(("", g, v, d, r, duration_s))
    result = []
    for n, (prefix, g, v, d, r, dur) in enumerate(specs):
        name = f"{prefix + '_' if prefix else ''}{g}_{v}_{d}_r{r}"
        sumo_seed = int(np.random.SeedSequence([seed, n]).generate_state(1)[0] % 2**31)
        # The sample keeps one observed track file (the demo's) to stay small.
        observed = prefix == "demo" or observe
        result.append(Spec(name, g, v, d, r, dur, sumo_seed, 1_700_000_000.0 + 3600.0 * n,
                           observed, warmup_s))
    return result


def held_out_intersections(profile: str, variants: int, geometries: List[str] = ()) -> List[str]:
    """Test intersections never seen in training: the last variant of every
    geometry, and every site of the held-out geometries (the sample, with one
    site per geometry, holds out the skewed one)."""
    if profile == "sample":
        return ["skewed_0"]
    held = [f"{g}_{variants - 1}" for g in GEOMETRIES]
    held += [f"{g}_{v}" for g in geometries for v in range(variants - 1)]
    return sorted(set(held), key=held.index)


def _window_agents(valid: np.ndarray, task: str, stride: int) -> List[int]:
    history, future = slicing.TASKS[task]
    starts = slicing.window_starts(valid.shape[1], history, future, stride)
    return [int(valid[:, s + history - 1].sum()) for s in starts]


def build_one(spec: Spec, seed: int, out: Path, stride: int, check: bool = False) -> Dict:
    inter = make_intersection(spec.geometry, spec.variant, seed)
    with tempfile.TemporaryDirectory(prefix="i2xsim_") as work:
        rec = simulate.run(inter, Path(work), spec.demand, spec.sumo_seed, spec.duration_s,
                           warmup_s=spec.warmup_s, start_epoch=spec.start_epoch)
    rec.scene.scene_id = spec.name
    folder = recording.write(rec, out / "recordings" / spec.name, observed=spec.observed,
                             can_fd=spec.name.startswith("demo"))
    meta = json.loads((folder / "meta.json").read_text())
    meta["window_agents_50+50"] = _window_agents(rec.scene.valid, "50+50", stride)
    (folder / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    if check:
        checks.check_recording(folder, recording.load(folder))
    return {"name": spec.name, "intersection_id": inter.intersection_id,
            "geometry": spec.geometry, "demand": spec.demand, "num_steps": rec.scene.num_steps,
            "num_agents": rec.scene.num_agents, "cycle_s": inter.cycle_s,
            "window_agents": meta["window_agents_50+50"],
            "max_within_100m": meta["agents_within_100m"]["max"]}


def geometry_table(built: List[Dict]) -> List[Dict]:
    rows = []
    for g in GEOMETRIES:
        recs = [b for b in built if b["geometry"] == g]
        if not recs:
            continue
        agents = [a for b in recs for a in b["window_agents"]]
        cycles = sorted({b["cycle_s"] for b in recs})
        rows.append({"geometry": g, "intersections": len({b["intersection_id"] for b in recs}),
                     "recordings": len(recs), "scenes_50+50": len(agents),
                     "agents_mean": round(float(np.mean(agents)), 1) if agents else 0.0,
                     "agents_max": int(max(agents)) if agents else 0,
                     "peak_within_100m": max(b["max_within_100m"] for b in recs),
                     "cycle_s": [min(cycles), max(cycles)]})
    return rows


def markdown_table(summary: Dict) -> str:
    lines = ["| geometry | sites | recordings | scenes (50+50) | agents per scene, mean | max | "
             "peak agents within 100 m | light cycle (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for row in summary["geometries"]:
        lo, hi = row["cycle_s"]
        cycle = f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"
        lines.append(f"| {row['geometry']} | {row['intersections']} | {row['recordings']} | "
                     f"{row['scenes_50+50']} | {row['agents_mean']} | {row['agents_max']} | "
                     f"{row['peak_within_100m']} | {cycle} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "out" / "dataset")
    ap.add_argument("--profile", choices=["default", "sample"], default="default")
    ap.add_argument("--variants", type=int, default=3, help="intersections per geometry (last = test)")
    ap.add_argument("--repeats", type=int, default=1, help="recordings per intersection and demand")
    ap.add_argument("--duration", type=float, default=300.0, help="seconds per recording")
    ap.add_argument("--stride", type=int, default=10, help="steps between window starts")
    ap.add_argument("--warmup", type=float, default=simulate.WARMUP_S,
                    help="seconds simulated before recording starts (queues build up)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--held-out-geometry", action="append", default=[], choices=GEOMETRIES,
                    help="put every site of this geometry in test (repeatable)")
    ap.add_argument("--observe", action="store_true",
                    help="also write tracks_observed.csv (roadside perception) per recording")
    ap.add_argument("--check", action="store_true",
                    help="reload every recording and check it against the data contract")
    args = ap.parse_args(argv)
    if args.variants < 2 and args.profile == "default":
        ap.error("--variants must be at least 2: the last one of each geometry is held out")

    started = time.time()
    if (args.out / "recordings").exists():
        shutil.rmtree(args.out / "recordings")
    args.out.mkdir(parents=True, exist_ok=True)
    specs = plan(args.profile, args.seed, args.variants, args.repeats, args.duration, args.warmup,
                 args.observe)
    try:
        from tqdm import tqdm
    except ImportError:  # progress bars are a nicety
        def tqdm(it, **_):
            return it
    with ProcessPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
        futures = [pool.submit(build_one, s, args.seed, args.out, args.stride, args.check) for s in specs]
        built = [f.result() for f in tqdm(futures, desc="recordings", unit="rec")]

    held = held_out_intersections(args.profile, args.variants, args.held_out_geometry)
    splits = {"held_out_intersections": held, "stride": args.stride, "tasks": {}}
    for task in slicing.TASKS:
        splits["tasks"][task] = slicing.split_windows(built, held, task, args.stride)
    (args.out / "splits.json").write_text(json.dumps(splits, separators=(",", ":")))
    size = sum(p.stat().st_size for p in args.out.rglob("*") if p.is_file())
    summary = {
        "seed": args.seed, "profile": args.profile, "variants": args.variants,
        "repeats": args.repeats, "duration_s": args.duration, "stride": args.stride,
        "held_out_intersections": held,
        "recordings": [{k: v for k, v in b.items() if k != "window_agents"} for b in built],
        "geometries": geometry_table(built),
        "windows": {t: {s: len(w) for s, w in splits["tasks"][t].items()} for t in slicing.TASKS},
    }
    (args.out / "dataset.json").write_text(json.dumps(summary, indent=1) + "\n")
    (args.out / "dataset.md").write_text(markdown_table(summary))
    print(markdown_table(summary))
    wall = time.time() - started
    print(f"{len(built)} recordings, {summary['windows']['50+50']} windows (50+50), "
          f"{size / 1e6:.1f} MB in {args.out}, {wall:.0f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
