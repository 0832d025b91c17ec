"""Evaluation on the held-out test split: JSON + markdown report.

    python3 -m i2xtraj evaluate --checkpoint RUN/checkpoint.pt --data DIR --out models/i2xtraj-rt \
        [--split train|test|all] [--ablation "w/o CSI=RUN_CSI/checkpoint.pt" ...]

Scored agents: present now with all T_f future steps observed. Reports the
model next to the baselines (baselines.py: CV = the last displacement carried
on; CV-velocity = the recording's or tracker's velocity at now; CV-recorded =
a real recording's own, possibly smoothed, velocity; CV-lane), per geometry,
per signal situation (agents whose nearest head changes colour within 3 s of
now versus the rest), physics and traffic-rule metrics (physics.py) of every
predictor and of the ground truth, the ablation, and the robustness to history
loss (10/30/50 % of past steps dropped) and latency (100..500 ms stale input).
The ratios of the model's minFDE to each CV carry a bootstrap interval over tracks.

With --cpp the generated C++ models the runtime runs (float and fixed point, every generated
size; cpp_models.py, tests/eval/i2xtraj_eval_runner) are scored on the same windows beside
PyTorch, fed exactly the card's inputs at the size that holds each window's agents, after a
check that the float model gives PyTorch's outputs on a few windows; report.md then opens with
the PyTorch / generated float / generated fixed table and the fixed-vs-float differences
against issue 19's target (within 2 % relative, MR within 1 point).

The checkpoint says what it was trained on (loader, scale, velocity rule,
task T_h/T_f, train fraction); data that differs is an error (check_loader),
as is a split of the training recording that overlaps its training steps.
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

from . import baselines, cpp_models, data, datasets, physics
from . import preprocess as pp
from . import scene_types as st
from .losses import to_map_frame
from .metrics import Accumulator
from .train import load_checkpoint

# A predictor returns map-frame paths [N, K, T_f, 2], or (paths, probabilities [N, K]).
Predictor = Callable[[data.Sample, Dict[str, np.ndarray]], object]
GROUND_TRUTH = "ground truth"
CPP_FLOAT, CPP_FIXED = "generated float (C++)", "generated fixed (C++)"
CPP_NAMES = (CPP_FLOAT, CPP_FIXED)


def model_predictor(net) -> Predictor:
    def predict(sample: data.Sample, frame: Dict[str, np.ndarray]):
        x = {k: torch.from_numpy(v) for k, v in data.graph_inputs(frame, sample.map_t.inputs).items()}
        with torch.no_grad():
            traj, logits = net(x)
            return to_map_frame(traj, x["agent_pose"]).numpy(), torch.softmax(logits, -1).numpy()
    return predict


def _paths(pred):
    return pred if isinstance(pred, np.ndarray) else pred[0]


def cv_predictor(t_f: int, dt: float) -> Predictor:
    """The velocity at now (CV-velocity). dt: the default step; a scene's own step wins
    (VTP-TL at 9 video frames is 0.3 s)."""
    return lambda sample, frame: baselines.cv(frame, t_f, sample.scene.dt or dt)


def cv_last_predictor(t_f: int) -> Predictor:
    """The last displacement carried on (CV)."""
    return lambda sample, frame: baselines.cv_last_displacement(frame, t_f)


def cv_recorded_predictor(t_f: int, dt: float) -> Predictor:
    return lambda sample, frame: baselines.cv_recorded(frame, t_f, sample.scene.dt or dt)


def baseline_predictors(t_f: int, dt: float, recorded: bool) -> Dict[str, Predictor]:
    out = {"CV": cv_last_predictor(t_f), "CV-velocity": cv_predictor(t_f, dt)}
    if recorded:
        out["CV-recorded"] = cv_recorded_predictor(t_f, dt)
    out["CV-lane"] = lane_predictor(t_f, dt)
    return out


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


def stop_lines(smp: data.Sample, t_f: int) -> physics.StopLines | None:
    """The sample's heads with a known stop line (scenes with a map only: without one a
    head's direction is unknown), red per future step from the recording's own signal states."""
    if smp.scene.map is None:
        return None
    heads = [(l, int(slot)) for l, slot in enumerate(smp.map_t.light_slot_of)
             if slot >= 0 and smp.map_t.light_known[slot] > 0]
    steps = np.clip(np.arange(smp.now + 1, smp.now + 1 + t_f), 0, smp.scene.num_steps - 1)
    red = np.zeros((t_f, len(heads)), bool)
    for j, (l, _) in enumerate(heads):
        red[:, j] = smp.scene.light_colors[steps, l, 0] == st.LIGHT_RED
    slots = [slot for _, slot in heads]
    return physics.StopLines(smp.map_t.light_position[slots].reshape(-1, 2),
                             smp.map_t.light_heading[slots].reshape(-1), red)


def evaluate_set(samples: List[data.Sample], predictors: Dict[str, Predictor], desc: str,
                 quiet: bool = False, with_physics: bool = False) -> Dict[str, dict]:
    """Overall, per geometry and per signal situation, for each predictor; with_physics
    adds physics.py's metrics per predictor and for the ground truth ("ground truth"),
    each under its "all" group's "physics" key, and keeps the per-agent final errors
    (`fde_by_track`) the bootstrap intervals need."""
    acc: Dict[str, Dict[str, Accumulator]] = {name: {} for name in predictors}
    phys: Dict[str, Dict[str, physics.PhysicsAccumulator]] = {name: {} for name in [*predictors, GROUND_TRUTH]}
    tracks: List[str] = []
    for smp in tqdm(samples, desc=desc, leave=False, disable=quiet):
        f = smp.frame
        scored = scored_mask(f)
        if not scored.any():
            continue
        near = f["meta_near_change"] > 0
        tracks += [f"{smp.scene.scene_id.split('@')[0]}:{i}" for i in f["meta_agent_ids"][scored]]
        context = _physics_context(smp, f, scored) if with_physics else None
        for name, predict in predictors.items():
            out = predict(smp, f)
            pred = _paths(out)
            groups = acc[name]
            for key in ["all", f"geometry:{smp.scene.geometry}"]:
                groups.setdefault(key, Accumulator()).add_scene(pred, f["target_map"], scored)
            for key, sel in [("signal:near_change", scored & near), ("signal:rest", scored & ~near)]:
                groups.setdefault(key, Accumulator()).add_agents(pred[sel], f["target_map"][sel])
            if context is not None:
                probs = None if isinstance(out, np.ndarray) else out[1][scored]
                for key in ["all", f"geometry:{smp.scene.geometry}"]:
                    phys[name].setdefault(key, physics.PhysicsAccumulator()).add(pred[scored], probs, **context)
        if context is not None:
            truth = {k: v for k, v in context.items() if k != "gt_red"}
            for key in ["all", f"geometry:{smp.scene.geometry}"]:
                phys[GROUND_TRUTH].setdefault(key, physics.PhysicsAccumulator()).add(
                    f["target_map"][scored][:, None], None, **truth)
    results = {name: {k: a.result() for k, a in sorted(groups.items())} for name, groups in acc.items()}
    if with_physics:
        for name in predictors:
            for key, a in phys[name].items():
                results[name][key]["physics"] = a.result()
            if "all" in results[name]:
                results[name]["all"]["fde_by_track"] = {"tracks": tracks, "minFDE": acc[name]["all"].agent["minFDE"]}
        results[GROUND_TRUTH] = {key: {"physics": a.result()} for key, a in sorted(phys[GROUND_TRUTH].items())}
    return results


def _red_context(smp: data.Sample, f, scored) -> dict:
    """stops and the ground truth's own red crossings, for PhysicsAccumulator.add."""
    stops = stop_lines(smp, f["target_map"].shape[1])
    gt_red = None
    if stops is not None:
        gt_red = physics.red_crossings(f["target_map"][scored][:, None], f["agent_pose"][scored, :2], stops)[:, 0]
    return {"stops": stops, "gt_red": gt_red}


def _physics_context(smp: data.Sample, f, scored) -> dict:
    t_f = f["target_map"].shape[1]
    stops = stop_lines(smp, t_f)
    start = f["agent_pose"][scored, :2]
    gt_red = None
    if stops is not None:
        gt_red = physics.red_crossings(f["target_map"][scored][:, None], start, stops)[:, 0]
    return {"start": start, "dt": smp.scene.dt, "raster": smp.raster, "stops": stops, "gt_red": gt_red}


def bootstrap_ratio(tracks: List[str], model_fde, base_fde, rounds: int = 1000, seed: int = 0) -> dict:
    """Ratio of mean minFDE (model / baseline) on the same agents, with a 95 % interval from
    resampling whole tracks (an agent's windows are not independent)."""
    keys, inverse = np.unique(np.asarray(tracks), return_inverse=True)
    m = np.bincount(inverse, weights=np.asarray(model_fde, float), minlength=len(keys))
    b = np.bincount(inverse, weights=np.asarray(base_fde, float), minlength=len(keys))
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(keys), size=(rounds, len(keys)))
    ratios = m[draws].sum(1) / np.maximum(b[draws].sum(1), 1e-12)
    lo, hi = np.percentile(ratios, [2.5, 97.5])
    return {"ratio": float(m.sum() / max(b.sum(), 1e-12)), "lo95": float(lo), "hi95": float(hi),
            "tracks": int(len(keys)), "agents": int(len(tracks))}


def robustness(samples: List[data.Sample], net, sizes, geo, quiet: bool) -> Dict[str, dict]:
    """History loss (random past steps dropped, now kept) and latency (input d steps stale)."""
    out: Dict[str, dict] = {}
    rng = np.random.default_rng(0)
    model = model_predictor(net)
    cv = cv_predictor(sizes.t_f, geo.dt_s)
    for rate in (0.1, 0.3, 0.5):
        acc_m, acc_c = Accumulator(), Accumulator()
        phys_m = physics.PhysicsAccumulator()
        for smp in tqdm(samples, desc=f"history loss {int(rate * 100)}%", leave=False, disable=quiet):
            keep = rng.random(smp.scene.valid.shape) >= rate
            f = pp.build_frame(smp.scene, smp.map_t, sizes, geo, now=smp.now, n_max=smp.frame["agent_feat"].shape[0],
                               history_valid=keep)
            scored = scored_mask(f)
            if scored.any():
                paths, probs = model(smp, f)
                acc_m.add_scene(paths, f["target_map"], scored)
                acc_c.add_scene(cv(smp, f), f["target_map"], scored)
                phys_m.add(paths[scored], probs[scored], f["agent_pose"][scored, :2], smp.scene.dt, smp.raster,
                           **_red_context(smp, f, scored))
        out[f"history_loss_{int(rate * 100)}"] = {"model": {**acc_m.result(), "physics": phys_m.result()},
                                                  "CV": acc_c.result()}
    for delay in (1, 2, 3, 4, 5):
        acc_m, acc_c = Accumulator(), Accumulator()
        phys_m = physics.PhysicsAccumulator()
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
                paths, probs = model(smp, f)
                acc_m.add_scene(paths[:, :, delay:], tgt, scored)
                acc_c.add_scene(cv(smp, f)[:, :, delay:], tgt, scored)
                phys_m.add(paths[scored], probs[scored], f["agent_pose"][scored, :2], smp.scene.dt)
        out[f"latency_{delay * 100}ms"] = {"model": {**acc_m.result(), "physics": phys_m.result()},
                                           "CV": acc_c.result()}
    return out


def add_arguments(p) -> None:
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True, help="folder for report.json and report.md")
    p.add_argument("--split", default="test",
                   help="real recordings: train, test or all; dataset folders: a split of splits.json or all; "
                        "anything else is an error")
    p.add_argument("--train-fraction", type=float, default=datasets.TRAIN_FRACTION,
                   help="real recordings: where train ends and test begins (fraction of the recording's time)")
    p.add_argument("--map", default="", help="SinD: the Lanelet2 .osm map (default: the recording's parent folder's)")
    p.add_argument("--stride", type=int, default=0, help="as for train")
    p.add_argument("--every", type=int, default=1, help="score every N-th window of the split (windows overlap)")
    p.add_argument("--limit", type=int, default=0, help="at most this many samples (0 = all)")
    p.add_argument("--ablation", action="append", default=[], help="NAME=CHECKPOINT, e.g. 'w/o CSI=runs/csi/checkpoint.pt'")
    p.add_argument("--ablation-note", default="", help="how the ablation models were trained")
    p.add_argument("--real", action="append", default=[],
                   help="LABEL=REPORT.json of a real recording's own evaluation (this command on sind:/vtp: data), "
                        "tabled next to CV in this report")
    p.add_argument("--bootstrap", type=int, default=1000, help="resamples of tracks for the ratio intervals")
    p.add_argument("--no-robustness", action="store_true")
    p.add_argument("--robustness-every", type=int, default=2, help="robustness runs on every N-th scored sample")
    p.add_argument("--cpp", action="store_true",
                   help="also score the generated C++ float and fixed-point models (target i2xtraj_eval_runner "
                        "of the host-release build)")
    p.add_argument("--cpp-runner", default="", help="the runner's path (default: $I2X_EVAL_RUNNER, else "
                                                    "build/host-release/tests/eval/i2xtraj_eval_runner)")
    p.add_argument("--cpp-parity-windows", type=int, default=4,
                   help="windows on which the generated float model is first checked against PyTorch")
    p.add_argument("--quiet", action="store_true")


def trained_loader(ckpt: dict) -> dict:
    """The loader a checkpoint was trained on; a checkpoint from before loaders were
    stored gets its data spec's kind, and on real data a velocity rule of "unknown"."""
    if ckpt.get("loader"):
        return dict(ckpt["loader"])
    spec = datasets.parse_spec(str(ckpt.get("data", ""))).to_dict()
    if spec["kind"] in ("sind", "vtp"):
        spec["velocity"] = "unknown (checkpoint predates causal velocities)"
    return spec


def check_loader(ckpt: dict, spec: datasets.LoaderSpec, split: str, train_fraction: float, sizes) -> None:
    """Raises ValueError where the data to score is not what the checkpoint was trained for."""
    from .train import check_task
    trained = trained_loader(ckpt)
    if trained["kind"] != spec.kind:
        raise ValueError(f"checkpoint trained on {trained['kind']} data ({trained['path']}), "
                         f"evaluated on {spec.kind} ({spec.path})")
    check_task(spec, sizes)
    if spec.kind not in ("sind", "vtp"):
        return
    for key, what in (("metres_per_px", "scale (metres per pixel)"), ("velocity", "velocity rule"),
                      ("frame_step", "frame step")):
        if trained.get(key) != getattr(spec, key):
            raise ValueError(f"checkpoint trained with {what} {trained.get(key)!r}, data has {getattr(spec, key)!r}")
    # A checkpoint trained on several recordings (train --data given more than once) lists them all.
    for one in ckpt.get("loaders") or [trained]:
        if Path(one["path"]).resolve() != Path(spec.path).resolve() or split == "train":
            continue
        fraction = float(ckpt.get("train_fraction", datasets.TRAIN_FRACTION))
        first = 0.0 if split == "all" else train_fraction
        if first < fraction:
            raise ValueError(f"split {split} from {first:.2f} of {spec.path} overlaps the checkpoint's training "
                             f"steps (the first {fraction:.2f}); use --train-fraction {fraction} or another recording")


def run(args) -> dict:
    if args.cpp:  # before any data is read: a missing runner says how to build it
        cpp_models.find_runner(args.cpp_runner or None)
    torch.set_num_threads(1)
    t0 = time.time()
    net, ckpt = load_checkpoint(Path(args.checkpoint))
    sizes, geo = net.sizes, net.geo
    spec = datasets.parse_spec(args.data, args.map)
    check_loader(ckpt, spec, args.split, args.train_fraction, sizes)
    split = datasets.load_split(args.data, args.split, every=max(args.every, 1), train_fraction=args.train_fraction,
                                map_path=args.map)
    scenes = split.scenes
    if not scenes:
        raise ValueError(f"data {args.data}, split {args.split}: no window to score")
    samples = data.make_samples(scenes, sizes, geo, stride=args.stride)
    cut = int(sum(int(s.frame["meta_agents_cut"]) for s in samples))
    if args.limit:
        samples = samples[: args.limit]
    recorded = any("meta_recorded_vel" in s.frame for s in samples)
    predictors = {"I2XTraj-RT": model_predictor(net), **baseline_predictors(sizes.t_f, geo.dt_s, recorded)}
    cpp = cpp_setup(args, net, samples) if args.cpp else None
    if cpp is not None:
        predictors.update(cpp["predictors"])
    results = evaluate_set(samples, predictors, "evaluate", args.quiet, with_physics=True)
    per_track = {name: r["all"].pop("fde_by_track") for name, r in results.items()
                 if "fde_by_track" in r.get("all", {}) and name not in CPP_NAMES}
    for name in CPP_NAMES:
        results.get(name, {}).get("all", {}).pop("fde_by_track", None)
    split_windows = (len(scenes) * max(args.every, 1) if spec.kind in ("sind", "vtp")
                     else datasets.split_size(args.data, args.split))
    report = {"data": args.data, "split": args.split, "samples": len(samples), "scenes": len(scenes),
              "split_windows": split_windows, "every": args.every,
              "agents_cut_over_n_max": cut, "checkpoint": str(args.checkpoint),
              "loader": spec.to_dict(), "trained_loader": trained_loader(ckpt),
              "train_fraction": args.train_fraction if spec.kind in ("sind", "vtp") else None,
              "load_report": split.load_report,
              "training": {k: ckpt.get(k) for k in ("epoch", "step", "elapsed_s", "train_scenes", "train_samples",
                                                    "world", "data", "init_from", "budget", "train_fraction")},
              "results": results}
    report["ratios"] = ratio_intervals(per_track, args.bootstrap)
    if cpp is not None:
        cpp["models"].close()
        report["cpp"] = cpp_summary(cpp, results)
    ablation = {"full": results["I2XTraj-RT"]["all"]}
    for spec_text in args.ablation:
        name, path = spec_text.split("=", 1)
        abl, abl_ckpt = load_checkpoint(Path(path))
        check_loader(abl_ckpt, spec, args.split, args.train_fraction, abl.sizes)
        r = evaluate_set(samples, {name: model_predictor(abl)}, name, args.quiet, with_physics=True)
        r[name]["all"].pop("fde_by_track", None)
        ablation[name] = {**r[name]["all"], "switches": abl_ckpt["switches"], "steps": abl_ckpt["step"],
                          "options": abl_ckpt.get("options")}
    report["ablation"] = ablation
    report["ablation_note"] = args.ablation_note
    if not args.no_robustness:
        subset = samples[:: max(args.robustness_every, 1)]
        report["robustness"] = robustness(subset, net, sizes, geo, args.quiet)
        report["robustness_samples"] = len(subset)
    report["real"] = [real_row(s) for s in args.real]
    report["summary"] = summary(results, report["ratios"], len(samples))
    report["evaluation_wall_s"] = round(time.time() - t0, 1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=1))
    (out / "report.md").write_text(markdown(report))
    return report["summary"]


def cpp_setup(args, net, samples) -> dict:
    """The runner, the float-vs-PyTorch check (ValueError past the exporter's parity bound: the
    table must compare models, not plumbing) and the two predictors."""
    models = cpp_models.CppModels(args.cpp_runner or None)
    parity = cpp_models.torch_parity(models, net, samples, max(args.cpp_parity_windows, 1))
    if parity["excess_over_bound"] > 0:
        models.close()
        raise ValueError(f"the generated float model differs from PyTorch beyond the parity bound "
                         f"({parity['bound']}) on the check windows: {parity}")
    models.counters = {k: type(v)() for k, v in models.counters.items()}  # the scoring run's own counts
    return {"models": models, "parity": parity,
            "predictors": {CPP_FLOAT: cpp_models.predictor(models, "float"),
                           CPP_FIXED: cpp_models.predictor(models, "fixed")}}


CPP_RELATIVE = ("minADE", "minFDE", "minJointADE", "minJointFDE")


def cpp_summary(cpp: dict, results: Dict[str, dict]) -> dict:
    """Fixed vs float per group: relative differences of the four displacement metrics, MR in
    points, and issue 19's target (each within 2 %, MR within 1 point) on the whole set."""
    groups = {}
    for key, fl in results[CPP_FLOAT].items():
        fx = results[CPP_FIXED].get(key)
        if fx is None:
            continue
        rel = {m: _ratio(fx[m] - fl[m], fl[m]) for m in CPP_RELATIVE if not math.isnan(fl.get(m, math.nan))}
        groups[key] = {"relative": rel, "MR_points": 100.0 * (fx["MR"] - fl["MR"])}
    whole = groups.get("all", {"relative": {}, "MR_points": math.nan})
    met = all(abs(v) <= 0.02 for v in whole["relative"].values()) and abs(whole["MR_points"]) <= 1.0
    return {"runner": str(cpp["models"].path), "sizes": cpp["models"].sizes, "parity": cpp["parity"],
            "counters": {k: dict(v) for k, v in cpp["models"].counters.items()},
            "fixed_vs_float": groups, "target_met": bool(met)}


def cpp_markdown(rep: dict) -> List[str]:
    c = rep.get("cpp")
    if not c:
        return []
    p = c["parity"]
    names = ["I2XTraj-RT", CPP_FLOAT, CPP_FIXED]
    labels = {"I2XTraj-RT": "PyTorch", CPP_FLOAT: "generated float (C++)", CPP_FIXED: "generated fixed (C++)"}
    whole = c["fixed_vs_float"]["all"]
    rel = ", ".join(f"{m} {100 * v:+.2f} %" for m, v in whole["relative"].items())
    lines = ["", "## PyTorch vs the generated C++ models (issue 19 item 5)", "",
             f"The same windows through PyTorch and through the generated C++ the runtime runs "
             f"(`{Path(c['runner']).name}`: the float and fixed-point classes at N = "
             f"{', '.join(map(str, c['sizes']))}, each window at the smallest size that holds its agents, "
             "fed the card's inputs). Check first: the generated float model vs PyTorch on "
             f"{p['windows']} windows (N = {', '.join(map(str, p['sizes']))}): max |diff| "
             f"{p['traj_map']:.2g} m on traj_map, {p['agent_probs']:.2g} on agent_probs, mode order "
             f"differs in {p['mode_order_mismatch']}; excess over the exporter's parity bound "
             f"({p['bound']}) {p['excess_over_bound']:.2g} (<= 0 passes).",
             "", f"Fixed vs float on the whole set: {rel}, MR {whole['MR_points']:+.2f} points; issue 19's "
             f"target (each within 2 % relative, MR within 1 point): **{'met' if c['target_met'] else 'NOT met'}**.",
             _runs_text(c["counters"].get("fixed", {})), "", HEADER]
    for name in names:
        lines.append(_row(labels[name], rep["results"][name]["all"]))
    keys = sorted(k for k in rep["results"][CPP_FLOAT] if k != "all")
    for key in keys:
        lines += ["", f"### {key}", "", HEADER]
        for name in names:
            if key in rep["results"][name]:
                lines.append(_row(labels[name], rep["results"][name][key]))
        g = c["fixed_vs_float"].get(key)
        if g:
            rel = ", ".join(f"{m} {100 * v:+.2f} %" for m, v in g["relative"].items() if not math.isnan(v))
            lines += ["", f"fixed vs float: {rel}, MR {g['MR_points']:+.2f} points"]
    return lines


def _runs_text(counts: dict) -> str:
    sizes = sorted((int(k[2:]), v) for k, v in counts.items() if k.startswith("N="))
    return (f"Fixed-point runs: {counts.get('windows', 0)} windows (by size: "
            f"{', '.join(f'N = {n}: {v}' for n, v in sizes)}); inputs saturated at the boundary (beyond their "
            f"calibrated range, counted by `saturated_inputs()`): {counts.get('saturated_inputs', 0)}; index "
            f"errors: {counts.get('index_errors', 0)}.")


def ratio_intervals(per_track: Dict[str, dict], rounds: int) -> Dict[str, dict]:
    """The model's minFDE over each baseline's on the same agents, bootstrapped over tracks."""
    model = per_track.get("I2XTraj-RT")
    if model is None or not model["tracks"]:
        return {}
    return {name: bootstrap_ratio(model["tracks"], model["minFDE"], r["minFDE"], rounds)
            for name, r in per_track.items() if name != "I2XTraj-RT"}


def summary(results: Dict[str, dict], ratios: Dict[str, dict], samples: int) -> dict:
    m, c = results["I2XTraj-RT"]["all"], results["CV"]["all"]
    cvs = [n for n in ("CV", "CV-velocity", "CV-recorded") if n in results]
    stronger = min(cvs, key=lambda n: results[n]["all"]["minFDE"])
    mp, gp = m.get("physics", {}), results[GROUND_TRUTH]["all"]["physics"]
    joint_ratio, mr_ratio = _ratio(m["minJointFDE"], c["minJointFDE"]), _ratio(m["MR"], c["MR"])
    return {
        "test_samples": samples, "minADE": m["minADE"], "minFDE": m["minFDE"], "MR": m["MR"],
        "minJointADE": m["minJointADE"], "minJointFDE": m["minJointFDE"], "minJointMR": m["minJointMR"],
        "minJointMR_any_agent": m["minJointMR_any_agent"],
        "CV_minFDE": c["minFDE"], "CV_MR": c["MR"], "CV_jointFDE": c["minJointFDE"],
        "CV_is": "last displacement",
        "joint_minFDE_vs_CV": joint_ratio, "MR_vs_CV": mr_ratio,
        "minFDE_vs_CV": ratios.get("CV"), "stronger_CV": stronger, "minFDE_vs_stronger_CV": ratios.get(stronger),
        "target_joint_minFDE_40pct_below_CV": bool(joint_ratio <= 0.6),
        "target_MR_below_half_CV": bool(mr_ratio < 0.5),
        "target_joint_minFDE_at_most_0.40_CV": bool(joint_ratio <= 0.40),
        "target_MR_at_most_0.39_CV": bool(mr_ratio <= 0.39),
        "top_mode_accel_median": mp.get("top_mode_accel_median"), "accel_p95": mp.get("accel_p95"),
        "gt_accel_p95": gp["accel_p95"], "red_crossing_rate_gt_clean": mp.get("red_crossing_rate_gt_clean"),
        "gt_red_crossing_rate": gp["red_crossing_rate"],
        "target_accel_p95_at_most_2x_gt": bool(mp.get("accel_p95", math.inf) <= 2 * gp["accel_p95"]),
    }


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
    summ = rep.get("summary", {})
    return {"label": label, "report": path, "data": rep["data"], "unit": unit, "split": rep.get("split"),
            "ratio": summ.get("minFDE_vs_stronger_CV"), "stronger_CV": summ.get("stronger_CV"),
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
            f"{r['minJointFDE']:.3f} | {r['minJointMR']:.3f} | {r.get('minJointMR_any_agent', float('nan')):.3f} | "
            f"{r['agents']} | {r['scenes']} |")


HEADER = ("| | minADE (m) | minFDE (m) | MR (2 m) | minJointADE | minJointFDE | minJointMR | minJointMR any agent | "
          "agents | scenes |\n|---|---|---|---|---|---|---|---|---|---|")

PHYSICS_HEADER = ("| | accel median (m/s^2) | accel p95 | jerk median (m/s^3) | jerk p95 | top mode accel median | "
                  "off drivable | red crossings (all) | red crossings (GT clean) | agent-modes checked |\n"
                  "|---|---|---|---|---|---|---|---|---|---|")


def _physics_row(name: str, p: dict) -> str:
    return (f"| {name} | {p['accel_median']:.2f} | {p['accel_p95']:.2f} | {p['jerk_median']:.2f} | {p['jerk_p95']:.2f} | "
            f"{p['top_mode_accel_median']:.2f} | {p['off_drivable_rate']:.3f} | {p['red_crossing_rate']:.4f} | "
            f"{p['red_crossing_rate_gt_clean']:.4f} | {p['red_checked']} |")


def physics_markdown(rep: dict) -> List[str]:
    lines = ["", "## Physics and traffic rules", "",
             "Implied acceleration and jerk from the present position through the predicted points (second and "
             "third differences / dt^2, dt^3; every step of every mode; top mode: median over agents of the most "
             "likely mode's per-path median), share of points off the drivable area (lanes widened by 2 m), and "
             "the share of agent-modes crossing a stop line while its head is red (all agents; GT clean: agents "
             "whose ground truth does not cross red). The ground truth row is the recorded future of the same "
             "agents (`physics.py`).", "", PHYSICS_HEADER]
    for name, groups in rep["results"].items():
        if "physics" in groups.get("all", {}):
            lines.append(_physics_row(name, groups["all"]["physics"]))
    ablation = [(n, r) for n, r in rep.get("ablation", {}).items() if n != "full" and "physics" in r]
    for name, r in ablation:
        lines.append(_physics_row(f"ablation: {name}", r["physics"]))
    keys = sorted({k for g in rep["results"].values() for k in g if k.startswith("geometry:")})
    for key in keys if len(keys) > 1 else []:
        lines += ["", f"### {key}", "", PHYSICS_HEADER]
        for name, groups in rep["results"].items():
            if "physics" in groups.get(key, {}):
                lines.append(_physics_row(name, groups[key]["physics"]))
    return lines


def ratio_markdown(rep: dict) -> List[str]:
    if not rep.get("ratios"):
        return []
    lines = ["", "## minFDE ratios", "",
             "The model's mean minFDE over each baseline's on the same agents; 95 % interval from resampling whole "
             f"tracks ({rep['ratios'][next(iter(rep['ratios']))]['tracks']} tracks). CV is the last displacement "
             "carried on; CV-velocity the recording's or tracker's velocity at now.", "",
             "| baseline | ratio | 95 % interval |", "|---|---|---|"]
    for name, r in rep["ratios"].items():
        lines.append(f"| {name} | {r['ratio']:.3f} | {r['lo95']:.3f} .. {r['hi95']:.3f} |")
    return lines


def markdown(rep: dict) -> str:
    s = rep["summary"]
    t = rep["training"]
    lines = [
        "# I2XTraj-RT evaluation report",
        "",
        f"Data `{rep['data']}`, split `{rep['split']}`: every {rep.get('every', 1)}. of "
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
        f"- issue 16: joint minFDE ratio {s['joint_minFDE_vs_CV']:.3f} (target <= 0.40): "
        f"{'met' if s['target_joint_minFDE_at_most_0.40_CV'] else 'NOT met'}; MR ratio {s['MR_vs_CV']:.3f} "
        f"(target <= 0.39): {'met' if s['target_MR_at_most_0.39_CV'] else 'NOT met'}",
        f"- paper-defined minJointMR (scene minJointFDE > 2 m) {s['minJointMR']:.3f}; any-agent variant "
        f"{s['minJointMR_any_agent']:.3f}",
        f"- implied acceleration p95 of modes {s['accel_p95']:.2f} m/s^2 vs ground truth {s['gt_accel_p95']:.2f} "
        f"(target <= 2x): {'met' if s['target_accel_p95_at_most_2x_gt'] else 'NOT met'}; top mode median "
        f"{s['top_mode_accel_median']:.2f} m/s^2",
        f"- red stop-line crossings of modes (GT clean) {s['red_crossing_rate_gt_clean']:.4f} vs ground truth's "
        f"{s['gt_red_crossing_rate']:.4f}",
        "",
    ]
    lines += cpp_markdown(rep)
    lines += [
        "",
        "## Model vs baselines",
        "",
        HEADER,
    ]
    scored = {n: g for n, g in rep["results"].items() if n != GROUND_TRUTH}
    for name, groups in scored.items():
        lines.append(_row(name, groups["all"]))
    keys = sorted({k for g in scored.values() for k in g if k != "all"})
    for key in keys:
        lines += ["", f"### {key}", "", HEADER]
        for name, groups in scored.items():
            if key in groups:
                lines.append(_row(name, groups[key]))
    lines += physics_markdown(rep) + ratio_markdown(rep)
    if rep.get("load_report"):
        lr = rep["load_report"]
        lines += ["", f"Loader: {lr['rows_used']} of {lr['rows_read']} input rows used; rejected per cause: "
                  f"{lr['rejected'] or 'none'}; map: {'yes' if lr['map'] else 'NONE'}; steps {lr['steps']} of "
                  f"{lr['recording_steps']} (train fraction {lr['train_fraction']})."]
    lines += ["", "Signal groups score agents (marginal metrics); joint columns there are empty (nan).", "",
              "## Ablation", "", rep.get("ablation_note") or "", "", HEADER]
    for name, r in rep["ablation"].items():
        lines.append(_row(name, r))
    if rep.get("real"):
        lines += ["", "## Real recordings", "",
                  "Each row is its own report by this command (split and train fraction in the row); minADE/minFDE "
                  "best of K modes, CV (last displacement) has one mode; the ratio is the model's minFDE over the "
                  "stronger CV's (last displacement or the recording's velocity) with a 95 % interval over tracks.", "",
                  "| recording, task | unit | split | model minADE | model minFDE | CV minADE | CV minFDE | "
                  "ratio vs stronger CV | agents | training |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in rep["real"]:
            ratio = r.get("ratio")
            ratio_text = (f"{ratio['ratio']:.3f} ({ratio['lo95']:.3f} .. {ratio['hi95']:.3f}) vs {r['stronger_CV']}"
                          if ratio else "n/a")
            lines.append(f"| {r['label']} | {r['unit']} | {r.get('split')} | {r['minADE']:.3f} | {r['minFDE']:.3f} | "
                         f"{r['CV_minADE']:.3f} | {r['CV_minFDE']:.3f} | {ratio_text} | {r['agents']} | "
                         f"{r['train_steps']} steps, {r['train_minutes']} min, {r['train_scenes']} windows |")
    if "robustness" in rep:
        lines += ["", "## Robustness", "", f"On {rep.get('robustness_samples')} of the samples above (CV here: "
                  "CV-velocity, the runtime's fallback).", "",
                  "| condition | model minADE | model minFDE | model MR | CV minADE | CV minFDE | model accel p95 | "
                  "model top mode accel median | model red crossings (GT clean) |",
                  "|---|---|---|---|---|---|---|---|---|"]
        nan = float("nan")
        for cond, r in rep["robustness"].items():
            m, c = r["model"], r["CV"]
            ph = m.get("physics", {})
            lines.append(f"| {cond} | {m['minADE']:.3f} | {m['minFDE']:.3f} | {m['MR']:.3f} | {c['minADE']:.3f} | "
                         f"{c['minFDE']:.3f} | {ph.get('accel_p95', nan):.2f} | "
                         f"{ph.get('top_mode_accel_median', nan):.2f} | {ph.get('red_crossing_rate_gt_clean', nan):.4f} |")
        lines.append("")
        lines.append("Latency d ms: the input ends d ms before now; errors are scored on the predicted steps after now.")
    return "\n".join(lines) + "\n"
