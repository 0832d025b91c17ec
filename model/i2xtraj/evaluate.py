"""Evaluation on the held-out test split: JSON + markdown report.

    python3 -m i2xtraj evaluate --checkpoint RUN/checkpoint.pt --data DIR --out models/i2xtraj-rt \
        [--ablation "w/o CSI=RUN_CSI/checkpoint.pt" ...]

Scored agents: present now with all T_f future steps observed. Reports the
model next to the CV and CV-along-the-lane baselines, per geometry, per signal
situation (agents whose nearest head changes colour within 3 s of now versus
the rest), the CSI/MAP/DSA ablation, and the robustness to history loss
(10/30/50 % of past steps dropped) and latency (100..500 ms stale input).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Callable, Dict, List

import numpy as np
import torch
from tqdm import tqdm

from . import baselines, data, datasets
from . import preprocess as pp
from .losses import to_map_frame
from .metrics import Accumulator
from .train import load_checkpoint

Predictor = Callable[[data.Sample, Dict[str, np.ndarray]], np.ndarray]


def model_predictor(net) -> Predictor:
    def predict(sample: data.Sample, frame: Dict[str, np.ndarray]) -> np.ndarray:
        x = {k: torch.from_numpy(v) for k, v in data.graph_inputs(frame, sample.map_t.inputs).items()}
        with torch.no_grad():
            traj, _ = net(x)
            return to_map_frame(traj, x["agent_pose"]).numpy()
    return predict


def cv_predictor(t_f: int, dt: float) -> Predictor:
    """dt: the default step; a scene's own step wins (VTP-TL at 9 video frames is 0.3 s)."""
    return lambda sample, frame: baselines.cv(frame, t_f, sample.scene.dt or dt)


def lane_predictor(t_f: int, dt: float) -> Predictor:
    followers: Dict[str, baselines.LaneFollower] = {}

    def predict(sample: data.Sample, frame: Dict[str, np.ndarray]) -> np.ndarray:
        if sample.scene.map is None or not sample.scene.map.lanes:
            return baselines.cv(frame, t_f, sample.scene.dt or dt)
        key = sample.scene.intersection_id
        if key not in followers:
            followers[key] = baselines.LaneFollower(sample.scene.map)
        return baselines.cv_lane(frame, followers[key], t_f, sample.scene.dt or dt)
    return predict


def scored_mask(frame) -> np.ndarray:
    return (frame["meta_exists"] > 0) & (frame["target_mask"].min(axis=1) > 0)


def evaluate_set(samples: List[data.Sample], predictors: Dict[str, Predictor], desc: str,
                 quiet: bool = False) -> Dict[str, dict]:
    """Overall, per geometry and per signal situation, for each predictor."""
    acc: Dict[str, Dict[str, Accumulator]] = {name: {} for name in predictors}
    for smp in tqdm(samples, desc=desc, leave=False, disable=quiet):
        f = smp.frame
        scored = scored_mask(f)
        if not scored.any():
            continue
        near = f["meta_near_change"] > 0
        for name, predict in predictors.items():
            pred = predict(smp, f)
            groups = acc[name]
            for key in ["all", f"geometry:{smp.scene.geometry}"]:
                groups.setdefault(key, Accumulator()).add_scene(pred, f["target_map"], scored)
            for key, sel in [("signal:near_change", scored & near), ("signal:rest", scored & ~near)]:
                groups.setdefault(key, Accumulator()).add_agents(pred[sel], f["target_map"][sel])
    return {name: {k: a.result() for k, a in sorted(groups.items())} for name, groups in acc.items()}


def robustness(samples: List[data.Sample], net, sizes, geo, quiet: bool) -> Dict[str, dict]:
    """History loss (random past steps dropped, now kept) and latency (input d steps stale)."""
    out: Dict[str, dict] = {}
    rng = np.random.default_rng(0)
    model = model_predictor(net)
    cv = cv_predictor(sizes.t_f, geo.dt_s)
    for rate in (0.1, 0.3, 0.5):
        acc_m, acc_c = Accumulator(), Accumulator()
        for smp in tqdm(samples, desc=f"history loss {int(rate * 100)}%", leave=False, disable=quiet):
            keep = rng.random(smp.scene.valid.shape) >= rate
            f = pp.build_frame(smp.scene, smp.map_t, sizes, geo, now=smp.now, n_max=smp.frame["agent_feat"].shape[0],
                               history_valid=keep)
            scored = scored_mask(f)
            if scored.any():
                acc_m.add_scene(model(smp, f), f["target_map"], scored)
                acc_c.add_scene(cv(smp, f), f["target_map"], scored)
        out[f"history_loss_{int(rate * 100)}"] = {"model": acc_m.result(), "CV": acc_c.result()}
    for delay in (1, 2, 3, 4, 5):
        acc_m, acc_c = Accumulator(), Accumulator()
        for smp in tqdm(samples, desc=f"latency {delay * 100} ms", leave=False, disable=quiet):
            then = smp.now - delay
            if then < sizes.t_h - 1 or not smp.scene.valid[:, then].any():
                continue
            f = pp.build_frame(smp.scene, smp.map_t, sizes, geo, now=then,
                               n_max=min(int(smp.scene.valid[:, then].sum()), sizes.n_max))
            scored = scored_mask(f)
            if scored.any():
                # The prediction made from stale input, scored on the steps after the true now.
                tgt = f["target_map"][:, delay:]
                acc_m.add_scene(model(smp, f)[:, :, delay:], tgt, scored)
                acc_c.add_scene(cv(smp, f)[:, :, delay:], tgt, scored)
        out[f"latency_{delay * 100}ms"] = {"model": acc_m.result(), "CV": acc_c.result()}
    return out


def add_arguments(p) -> None:
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True, help="folder for report.json and report.md")
    p.add_argument("--split", default="test")
    p.add_argument("--stride", type=int, default=0, help="as for train")
    p.add_argument("--every", type=int, default=1, help="score every N-th window of the split (windows overlap)")
    p.add_argument("--limit", type=int, default=0, help="at most this many samples (0 = all)")
    p.add_argument("--ablation", action="append", default=[], help="NAME=CHECKPOINT, e.g. 'w/o CSI=runs/csi/checkpoint.pt'")
    p.add_argument("--ablation-note", default="", help="how the ablation models were trained")
    p.add_argument("--real", action="append", default=[],
                   help="LABEL=REPORT.json of a real recording's own evaluation (this command on sind:/vtp: data), "
                        "tabled next to CV in this report")
    p.add_argument("--no-robustness", action="store_true")
    p.add_argument("--robustness-every", type=int, default=2, help="robustness runs on every N-th scored sample")
    p.add_argument("--quiet", action="store_true")


def run(args) -> dict:
    torch.set_num_threads(1)
    t0 = time.time()
    net, ckpt = load_checkpoint(Path(args.checkpoint))
    sizes, geo = net.sizes, net.geo
    split = datasets.load_split(args.data, args.split, every=max(args.every, 1))
    scenes = split.scenes
    samples = data.make_samples(scenes, sizes, geo, stride=args.stride)
    cut = int(sum(int(s.frame["meta_agents_cut"]) for s in samples))
    if args.limit:
        samples = samples[: args.limit]
    predictors = {"I2XTraj-RT": model_predictor(net), "CV": cv_predictor(sizes.t_f, geo.dt_s),
                  "CV-lane": lane_predictor(sizes.t_f, geo.dt_s)}
    results = evaluate_set(samples, predictors, "evaluate", args.quiet)
    report = {"data": args.data, "split": args.split, "samples": len(samples), "scenes": len(scenes),
              "split_windows": datasets.split_size(args.data, args.split), "every": args.every,
              "agents_cut_over_n_max": cut, "checkpoint": str(args.checkpoint),
              "training": {k: ckpt.get(k) for k in ("epoch", "step", "elapsed_s", "train_scenes", "train_samples",
                                                    "world", "data", "init_from")},
              "results": results}
    ablation = {"full": results["I2XTraj-RT"]["all"]}
    for spec in args.ablation:
        name, path = spec.split("=", 1)
        abl, abl_ckpt = load_checkpoint(Path(path))
        r = evaluate_set(samples, {name: model_predictor(abl)}, name, args.quiet)
        ablation[name] = {**r[name]["all"], "switches": abl_ckpt["switches"], "steps": abl_ckpt["step"]}
    report["ablation"] = ablation
    report["ablation_note"] = args.ablation_note
    if not args.no_robustness:
        subset = samples[:: max(args.robustness_every, 1)]
        report["robustness"] = robustness(subset, net, sizes, geo, args.quiet)
        report["robustness_samples"] = len(subset)
    report["real"] = [real_row(spec) for spec in args.real]
    m, c = results["I2XTraj-RT"]["all"], results["CV"]["all"]
    report["summary"] = {
        "test_samples": len(samples), "minADE": m["minADE"], "minFDE": m["minFDE"], "MR": m["MR"],
        "minJointADE": m["minJointADE"], "minJointFDE": m["minJointFDE"], "minJointMR": m["minJointMR"],
        "CV_minFDE": c["minFDE"], "CV_MR": c["MR"], "CV_jointFDE": c["minJointFDE"],
        "joint_minFDE_vs_CV": _ratio(m["minJointFDE"], c["minJointFDE"]),
        "MR_vs_CV": _ratio(m["MR"], c["MR"]),
        "target_joint_minFDE_40pct_below_CV": bool(_ratio(m["minJointFDE"], c["minJointFDE"]) <= 0.6),
        "target_MR_below_half_CV": bool(_ratio(m["MR"], c["MR"]) < 0.5),
    }
    report["evaluation_wall_s"] = round(time.time() - t0, 1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=1))
    (out / "report.md").write_text(markdown(report))
    return report["summary"]


def real_row(spec: str) -> dict:
    """One real recording's model and CV errors from its report.json; VTP-TL in pixels
    when its data spec gives metres per pixel (D2-TPred reports pixels)."""
    label, path = spec.split("=", 1)
    rep = json.loads(Path(path).read_text())
    parts = str(rep["data"]).split(":")
    scale, unit = 1.0, "m"
    if parts[0] == "vtp" and len(parts) > 3:
        scale, unit = 1.0 / float(parts[3]), "px"
    m, c = rep["results"]["I2XTraj-RT"]["all"], rep["results"]["CV"]["all"]
    t = rep["training"]
    return {"label": label, "report": path, "data": rep["data"], "unit": unit,
            "minADE": m["minADE"] * scale, "minFDE": m["minFDE"] * scale,
            "CV_minADE": c["minADE"] * scale, "CV_minFDE": c["minFDE"] * scale, "agents": m["agents"],
            "train_steps": t.get("step"), "train_minutes": round(float(t.get("elapsed_s") or 0) / 60.0, 1),
            "train_scenes": t.get("train_scenes")}


def _init_text(init) -> str:
    if not init:
        return ""
    return (f" Of these, the first {init.get('step')} steps ({float(init.get('elapsed_s') or 0) / 60:.1f} min) are the "
            f"run it started from (`train --init`), on {init.get('train_scenes')} windows of `{init.get('data')}`.")


def _ratio(a: float, b: float) -> float:
    return float(a / b) if b and not math.isnan(b) else float("nan")


def _row(name: str, r: dict) -> str:
    return (f"| {name} | {r['minADE']:.3f} | {r['minFDE']:.3f} | {r['MR']:.3f} | {r['minJointADE']:.3f} | "
            f"{r['minJointFDE']:.3f} | {r['minJointMR']:.3f} | {r['agents']} | {r['scenes']} |")


HEADER = ("| | minADE (m) | minFDE (m) | MR (2 m) | minJointADE | minJointFDE | minJointMR | agents | scenes |\n"
          "|---|---|---|---|---|---|---|---|---|")


def markdown(rep: dict) -> str:
    s = rep["summary"]
    t = rep["training"]
    lines = [
        "# I2XTraj-RT evaluation report",
        "",
        f"Data `{rep['data']}`, split `{rep['split']}` (held-out intersections): every {rep.get('every', 1)}. of "
        f"{rep.get('split_windows', rep['scenes'])} windows, {rep['scenes']} scored windows, {rep['samples']} samples; "
        f"agents cut over N_max: {rep['agents_cut_over_n_max']}.",
        f"Model trained {t.get('step')} steps, {t.get('epoch')} epochs, {float(t.get('elapsed_s') or 0) / 60:.1f} min "
        f"wall on {t.get('world')} process(es), {t.get('train_scenes')} training scenes / {t.get('train_samples')} "
        "samples." + _init_text(t.get("init_from")) + " Produced by `python3 -m i2xtraj evaluate` (command in "
        "models/README.md).",
        "",
        "## Targets",
        "",
        f"- joint minFDE {s['minJointFDE']:.3f} m vs CV {s['CV_jointFDE']:.3f} m: ratio {s['joint_minFDE_vs_CV']:.3f} "
        f"(target <= 0.60): {'met' if s['target_joint_minFDE_40pct_below_CV'] else 'NOT met'}",
        f"- marginal MR {s['MR']:.3f} vs CV {s['CV_MR']:.3f}: ratio {s['MR_vs_CV']:.3f} (target < 0.50): "
        f"{'met' if s['target_MR_below_half_CV'] else 'NOT met'}",
        "",
        "## Model vs baselines",
        "",
        HEADER,
    ]
    for name, groups in rep["results"].items():
        lines.append(_row(name, groups["all"]))
    keys = sorted({k for g in rep["results"].values() for k in g if k != "all"})
    for key in keys:
        lines += ["", f"### {key}", "", HEADER]
        for name, groups in rep["results"].items():
            if key in groups:
                lines.append(_row(name, groups[key]))
    lines += ["", "Signal groups score agents (marginal metrics); joint columns there are empty (nan).", "",
              "## Ablation (CSI, MAP, DSA)", "", rep.get("ablation_note") or "", "", HEADER]
    for name, r in rep["ablation"].items():
        lines.append(_row(name, r))
    if rep.get("real"):
        lines += ["", "## Real recordings", "",
                  "Each model trained on the first 70 % of one recording's time and evaluated on the rest (its own "
                  "report, by this command); minADE/minFDE best of K modes, CV has one mode.", "",
                  "| recording, task | unit | model minADE | model minFDE | CV minADE | CV minFDE | agents | training |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in rep["real"]:
            lines.append(f"| {r['label']} | {r['unit']} | {r['minADE']:.3f} | {r['minFDE']:.3f} | {r['CV_minADE']:.3f} | "
                         f"{r['CV_minFDE']:.3f} | {r['agents']} | {r['train_steps']} steps, {r['train_minutes']} min, "
                         f"{r['train_scenes']} windows |")
    if "robustness" in rep:
        lines += ["", "## Robustness", "", f"On {rep.get('robustness_samples')} of the samples above.", "",
                  "| condition | model minADE | model minFDE | model MR | CV minADE | CV minFDE |",
                  "|---|---|---|---|---|---|"]
        for cond, r in rep["robustness"].items():
            m, c = r["model"], r["CV"]
            lines.append(f"| {cond} | {m['minADE']:.3f} | {m['minFDE']:.3f} | {m['MR']:.3f} | {c['minADE']:.3f} | "
                         f"{c['minFDE']:.3f} |")
        lines.append("")
        lines.append("Latency d ms: the input ends d ms before now; errors are scored on the predicted steps after now.")
    return "\n".join(lines) + "\n"
