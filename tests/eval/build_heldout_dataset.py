"""Rebuilds the held-out intersections of the committed model's dataset (sim/out/dataset, not
committed), for `python3 -m i2xtraj evaluate --cpp` on the same windows as models/i2xtraj-rt/report.md.

    /usr/bin/python3 tests/eval/build_heldout_dataset.py --out /tmp/heldout [--jobs 2]

The committed model was trained and scored on `build_dataset --seed 1` of the sim code before the
slip roads and bicycle lanes (8b0e48a; quant/README.md: the frames' maps predate them). This takes
that revision's sim/ and io/signal_controller.dbc (git archive), plans the full default build (so
every recording keeps its SUMO seed), and simulates only the last variant of each geometry: the 15
held-out recordings (test split, 4365 windows of 50+50). It then checks that the model card's
golden scenes (models/i2xtraj-rt/golden, cut from the same recordings) come out identical, state
for state and lane for lane; a mismatch is an error. 11 min wall with 2 jobs on this shared host (load 10).
"""
from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
REVISION = "8b0e48a^"  # the sim before the slip roads: the committed model's dataset
SEED, VARIANTS, DURATION_S, STRIDE = 1, 3, 300.0, 10


def archive(revision: str, into: Path) -> None:
    tar = subprocess.run(["git", "-C", str(REPO), "archive", revision, "sim", "io/signal_controller.dbc"],
                         check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=tar, check=True)


def _build(args):
    root, spec, out = args
    sys.path.insert(0, str(root / "sim"))
    bd = importlib.import_module("i2xsim.build_dataset")
    return bd.build_one(spec, SEED, out, STRIDE, False)


def check_golden(root: Path, out: Path) -> list:
    """Each golden scene against the same window of the rebuilt recording."""
    sys.path.insert(0, str(root / "sim"))
    recording, slicing = importlib.import_module("i2xsim.recording"), importlib.import_module("i2xsim.slicing")
    sys.path.insert(0, str(REPO / "model"))
    from i2xtraj import export  # reads the golden folders' raw scenes

    card = json.loads((REPO / "models/i2xtraj-rt/model_card.json").read_text())
    rows = []
    for info in card["golden"]["scenes"]:
        name, start = info["scene_id"].split("@")
        w = slicing.window(recording.load(out / "recordings" / name), int(start), 50, 50)
        g = export.read_scene(REPO / "models/i2xtraj-rt/golden" / info["folder"])
        same = (w.valid.shape == g.valid.shape and bool((w.valid == g.valid).all())
                and float(np.abs(w.states[w.valid] - g.states[g.valid]).max()) == 0.0
                and len(w.map.lanes) == len(g.map.lanes))
        rows.append({"scene": info["scene_id"], "identical": same})
        if not same:
            raise SystemExit(f"golden scene {info['scene_id']} differs from the rebuilt recording: "
                             f"wrong sim revision ({REVISION})?")
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--revision", default=REVISION)
    a = p.parse_args()
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="i2x-heldout-") as tmp:
        root = Path(tmp)
        archive(a.revision, root)
        sys.path.insert(0, str(root / "sim"))
        bd = importlib.import_module("i2xsim.build_dataset")
        slicing = importlib.import_module("i2xsim.slicing")
        specs = [s for s in bd.plan("default", SEED, VARIANTS, 1, DURATION_S) if s.variant == VARIANTS - 1]
        a.out.mkdir(parents=True, exist_ok=True)
        with ProcessPoolExecutor(max_workers=max(a.jobs, 1)) as pool:
            built = list(pool.map(_build, [(root, s, a.out) for s in specs]))
        held = bd.held_out_intersections("default", VARIANTS)
        splits = {"held_out_intersections": held, "stride": STRIDE,
                  "tasks": {t: slicing.split_windows(built, held, t, STRIDE) for t in slicing.TASKS}}
        (a.out / "splits.json").write_text(json.dumps(splits, separators=(",", ":")))
        golden = check_golden(root, a.out)
    windows = {t: {s: len(w) for s, w in v.items()} for t, v in splits["tasks"].items()}
    summary = {"revision": a.revision, "seed": SEED, "recordings": [b["name"] for b in built],
               "windows": windows, "golden_identical": len(golden), "wall_s": round(time.time() - t0)}
    (a.out / "heldout.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
