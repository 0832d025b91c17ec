"""Physics of a checkpoint's predictions on one whole recording (the demo's), as the issue measured it:

    python3 -m i2xtraj.demo_physics --checkpoint RUN/checkpoint.pt \\
        [--recording ../sim/sample/recordings/demo_medium_0_sparse_r0] [--every 50] [--observed]

Every `every`-th step with a full history is one cycle; every agent present then is
scored (no future needed): the median over agents of the most likely mode's
per-path median implied acceleration (physics.py), and the same over all modes;
the recording's own tracks (tracks.csv, also with --observed) give the ground
truth's per-step median and p95.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from . import physics
from . import preprocess as pp
from .evaluate import model_predictor
from .data import Sample
from .train import load_checkpoint

DEMO = Path(__file__).resolve().parents[2] / "sim" / "sample" / "recordings" / "demo_medium_0_sparse_r0"


def load(recording: Path, observed: bool):
    """(the scene the model sees, the recording's own tracks)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "sim"))
    from i2xsim import recording as rec
    scene = rec.load(recording, observed=observed)
    return scene, (rec.load(recording) if observed else scene)


def measure(net, scene, truth, every: int) -> dict:
    sizes, geo = net.sizes, net.geo
    map_t = pp.build_map(scene, sizes, geo)
    predict = model_predictor(net)
    top, every_mode = [], []
    for now in range(sizes.t_h - 1, scene.num_steps, every):
        present = int(scene.valid[:, now].sum())
        if present == 0:
            continue
        frame = pp.build_frame(scene, map_t, sizes, geo, now=now, n_max=min(present, sizes.n_max))
        paths, probs = predict(Sample(scene, now, map_t, frame, None), frame)
        acc = physics.implied_acceleration(paths, frame["agent_pose"][:, :2], scene.dt)  # [n, K, T-1]
        best = np.argmax(probs, axis=1)
        top.append(np.median(acc[np.arange(len(best)), best], axis=-1))
        every_mode.append(np.median(acc, axis=-1).ravel())
    xy = truth.states[..., :2].astype(np.float64)
    ok = truth.valid[:, 2:] & truth.valid[:, 1:-1] & truth.valid[:, :-2]
    gt = np.linalg.norm(xy[:, 2:] - 2 * xy[:, 1:-1] + xy[:, :-2], axis=-1)[ok] / truth.dt**2
    return {"cycles": len(top), "agents": int(sum(len(t) for t in top)),
            "top_mode_accel_median": float(np.median(np.concatenate(top))),
            "all_modes_accel_median": float(np.median(np.concatenate(every_mode))),
            "ground_truth_accel_median": float(np.median(gt)), "ground_truth_accel_p95": float(np.percentile(gt, 95))}


def run(checkpoint: Path, recording: Path, every: int, observed: bool) -> dict:
    torch.set_num_threads(1)
    net, _ = load_checkpoint(checkpoint)
    scene, truth = load(recording, observed)
    return {"checkpoint": str(checkpoint), "recording": str(recording), "observed": observed,
            **measure(net, scene, truth, every)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python3 -m i2xtraj.demo_physics", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--recording", default=str(DEMO))
    p.add_argument("--every", type=int, default=50)
    p.add_argument("--observed", action="store_true", help="the perception-like tracks (tracks_observed.csv)")
    a = p.parse_args(argv)
    print(json.dumps(run(Path(a.checkpoint), Path(a.recording), max(a.every, 1), a.observed), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
