"""Export: ONNX (opset 17, static shapes, checked op set), model card, golden I/O, calibration set.

    python3 -m i2xtraj export --checkpoint RUN/checkpoint.pt --data DIR --out models/i2xtraj-rt
"""
from __future__ import annotations

import hashlib
import json
import shutil
from dataclasses import asdict
from pathlib import Path
from typing import Dict, List

import numpy as np
import onnx
import torch
from tqdm import tqdm

from . import data, datasets, ort
from . import preprocess as pp
from . import scene_types as st
from .config import (AGENT_FEATURES, EDGE_FEATURES, LANE_FEATURES, LIGHT_DIR_FEATURES, LIGHT_TIME_FEATURES, Geometry,
                     Sizes, mode_bounds)
from .model import OUTPUT_NAMES, ExportWrapper, parameter_count
from .onnx_ops import check_ops
from .train import load_checkpoint

OPSET = 17
ONNX_FILE = "i2xtraj_rt.onnx"
WEIGHTS_FILE = "i2xtraj_rt.pt"  # the torch weights behind the ONNX file, for the golden test
CARD_FILE = "model_card.json"
NAME = "i2xtraj-rt"
VERSION = "0.1.0"

EDGE = [{"name": n, "unit": u} for n, u in EDGE_FEATURES]
ONEHOT_NORM = "none (one-hot / 0-1 flags)"


def input_specs(geo: Geometry) -> Dict[str, dict]:
    """Meaning, features and normalisation of every graph input (the card's text)."""
    edge_norm = f"distance / {geo.dist_scale_m} m; time / {geo.dt_scale_s} s; cos/sin unscaled; masked entries 0"
    return {
        "lane_attr": dict(static=True, meaning="lane segment attributes (lanes sorted by lane_id, cut into equal "
                          f"pieces of at most {geo.segment_length_m} m in driving order); padding rows 0",
                          features=[{"name": n, "unit": u} for n, u in LANE_FEATURES],
                          normalization=f"length / {geo.segment_length_m} m"),
        "lane_nbr_index": dict(static=True, meaning="lane graph: the k_lane_lane nearest other segments (centre "
                               f"distance <= {geo.lane_radius_m} m, ties by lower index); 0 where unused",
                               features=[], normalization="index into lane rows"),
        "lane_nbr_edge": dict(static=True, meaning="polar edge of each lane-graph neighbour in the segment's frame",
                              features=EDGE, normalization=edge_norm),
        "lane_nbr_mask": dict(static=True, meaning="1 where lane_nbr_index is used", features=[],
                              normalization=ONEHOT_NORM),
        "light_dir": dict(static=True, meaning="controlled movement of each signal head slot (one-hot)",
                          features=[{"name": n, "unit": u} for n, u in LIGHT_DIR_FEATURES], normalization=ONEHOT_NORM),
        "mode_bounds": dict(static=True, meaning="the K maneuver intervals [lo, hi) on 5 s endpoint displacement from "
                            "the intersection diameter D: [0,1), [1,D/(K-2)), ..., [D, inf) with inf read as "
                            f"{geo.mode_bound_cap_m} m", features=[{"name": "lo", "unit": "m"}, {"name": "hi", "unit": "m"}],
                            normalization=f"metres / {geo.mode_bound_scale_m}"),
        "agent_feat": dict(static=False, meaning="frame-independent node attributes of each agent (sorted by track id) "
                           "at each history step (oldest first, newest = now); 0 where agent_mask is 0",
                           features=[{"name": n, "unit": u} for n, u in AGENT_FEATURES],
                           normalization=f"speed / {geo.speed_scale_mps}, length / {geo.length_scale_m}, "
                           f"width / {geo.width_scale_m}, step / {geo.step_scale_m}; angles read 0 below "
                           f"{geo.still_speed_mps} m/s or {geo.still_step_m} m"),
        "agent_mask": dict(static=False, meaning="1 where the agent was observed at that history step; padding rows 0",
                           features=[], normalization=ONEHOT_NORM),
        "hist_edge": dict(static=False, meaning="polar edge from the agent's pose now to its pose at each history step",
                          features=EDGE, normalization=edge_norm),
        "agent_nbr_index": dict(static=False, meaning=f"the k_agents nearest other agents within {geo.radius_m} m now "
                                "(ties by lower row); 0 where unused", features=[], normalization="index into agent rows"),
        "agent_nbr_edge": dict(static=False, meaning="polar edge to each neighbour (its pose now, in the agent's frame)",
                               features=EDGE, normalization=edge_norm),
        "agent_nbr_mask": dict(static=False, meaning="1 where agent_nbr_index is used", features=[],
                               normalization=ONEHOT_NORM),
        "lane_index": dict(static=False, meaning=f"the k_lanes nearest lane segment centres within {geo.lane_radius_m} "
                           "m (ties by lower index); 0 where unused", features=[], normalization="index into lane rows"),
        "lane_edge": dict(static=False, meaning="polar edge to each chosen lane segment (centre, heading)",
                          features=EDGE, normalization=edge_norm),
        "lane_edge_mask": dict(static=False, meaning="1 where lane_index is used", features=[],
                               normalization=ONEHOT_NORM),
        "light_edge": dict(static=False, meaning="polar edge to each signal head slot (stop-line position, heading of "
                           "its lane); 0 where light_mask is 0", features=EDGE, normalization=edge_norm),
        "light_time": dict(static=False, meaning="continuous signal state per head slot: for red, green, yellow the "
                           "negative remaining time if that colour shows now, else the time until it begins from the "
                           f"next two colours, else {geo.light_horizon_s} s",
                           features=[{"name": n, "unit": u} for n, u in LIGHT_TIME_FEATURES],
                           normalization=f"seconds, clipped to [-{geo.light_horizon_s}, {geo.light_horizon_s}]; the "
                           f"graph applies PE_d = sin(t_d / ({geo.t_omega_s} * (1/3)^d))"),
        "light_mask": dict(static=False, meaning="1 for a head slot with a known colour now", features=[],
                           normalization=ONEHOT_NORM),
        "agent_pose": dict(static=False, meaning="the agent's pose now, used only to turn the output into the map frame",
                           features=[{"name": "x", "unit": "m"}, {"name": "y", "unit": "m"},
                                     {"name": "cos_heading", "unit": "1"}, {"name": "sin_heading", "unit": "1"}],
                           normalization="none"),
    }


OUTPUT_SPECS = {
    "traj_map": ("predicted positions per agent, scene mode (most likely first) and future step, map frame",
                 [{"name": "x", "unit": "m"}, {"name": "y", "unit": "m"}]),
    "traj_local": ("the same in each agent's frame now (x forward, y left)",
                   [{"name": "x", "unit": "m"}, {"name": "y", "unit": "m"}]),
    "agent_probs": ("per agent, probability P_k of each scene mode's maneuver interval, in the sorted mode order", []),
    "scene_probs": ("per scene mode, mean over present agents of P_k; sorted descending", []),
    "mode_order": ("the maneuver interval index (0..K-1) of each sorted scene mode", []),
}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def export_onnx(net, sizes: Sizes, example: Dict[str, np.ndarray], path: Path) -> Dict[str, int]:
    wrapper = ExportWrapper(net, pp.GRAPH_INPUTS).eval()
    args = tuple(torch.from_numpy(example[n]) for n in pp.GRAPH_INPUTS)
    with torch.no_grad():
        torch.onnx.export(wrapper, args, str(path), opset_version=OPSET, input_names=pp.GRAPH_INPUTS,
                          output_names=OUTPUT_NAMES, do_constant_folding=True)
    model = onnx.load(str(path))
    onnx.checker.check_model(model, full_check=True)
    return check_ops(model)


def torch_outputs(net, inputs: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
    wrapper = ExportWrapper(net, pp.GRAPH_INPUTS).eval()
    with torch.no_grad():
        outs = wrapper(*[torch.from_numpy(inputs[n]) for n in pp.GRAPH_INPUTS])
    return {n: o.numpy() for n, o in zip(OUTPUT_NAMES, outs)}


def _trim(tensors: Dict[str, np.ndarray], n_max: int, rows: int) -> Dict[str, np.ndarray]:
    return {k: (v[:rows] if v.ndim >= 1 and v.shape[0] == n_max and k in ROW_TENSORS else v) for k, v in tensors.items()}


ROW_TENSORS = set(pp.GRAPH_INPUTS_FRAME) - {"light_time", "light_mask"} | {"traj_map", "traj_local", "agent_probs"}


def _short(v) -> float:
    """The shortest decimal that reads back as the same float32 (keeps JSON small)."""
    return float(np.format_float_positional(np.float32(v), unique=True))


def write_map_json(m: st.MapData, path: Path) -> None:
    lanes = [{"lane_id": l.lane_id, "centerline": [[_short(x), _short(y)] for x, y in np.asarray(l.centerline)],
              "turn_direction": int(l.turn_direction), "is_intersection": bool(l.is_intersection),
              "has_traffic_control": bool(l.has_traffic_control), "predecessors": list(l.predecessors),
              "successors": list(l.successors), "l_neighbor_id": l.l_neighbor_id, "r_neighbor_id": l.r_neighbor_id,
              "signal_group": l.signal_group} for _, l in sorted(m.lanes.items())]
    path.write_text(json.dumps({"center": [_short(v) for v in m.center], "diameter": float(m.diameter),
                                "lanes": lanes}))


def write_scene_json(scene: st.Scene, folder: Path, map_file: str) -> None:
    """The raw scene: metadata as JSON (the map in a shared file), the arrays as raw tensors."""
    meta = {
        "scene_id": scene.scene_id, "intersection_id": scene.intersection_id, "geometry": scene.geometry,
        "dt": scene.dt, "history_steps": scene.history_steps, "future_steps": scene.future_steps,
        "light_lane_ids": list(scene.light_lane_ids), "map_file": map_file,
    }
    (folder / "scene.json").write_text(json.dumps(meta, indent=1))
    ort.write_tensors(folder, {
        "timestamps": scene.timestamps.astype(np.float32), "agent_ids": scene.agent_ids.astype(np.int64),
        "agent_types": scene.agent_types.astype(np.int64), "states": scene.states.astype(np.float32),
        "valid": scene.valid.astype(np.float32), "light_positions": scene.light_positions.astype(np.float32),
        "light_directions": scene.light_directions.astype(np.int64),
        "light_colors": scene.light_colors.astype(np.int64), "light_remaining": scene.light_remaining.astype(np.float32),
    }, "scene_arrays.json", prefix="scene_")


def read_scene(folder: Path) -> st.Scene:
    """The raw scene of a golden folder (inverse of write_scene_json)."""
    meta = json.loads((folder / "scene.json").read_text())
    arr = ort.read_tensors(folder, "scene_arrays.json")
    m = json.loads((folder / meta["map_file"]).read_text())
    lanes = {l["lane_id"]: st.Lane(l["lane_id"], np.asarray(l["centerline"], np.float32), l["turn_direction"],
                                   l["is_intersection"], l["has_traffic_control"], l["predecessors"], l["successors"],
                                   l["l_neighbor_id"], l["r_neighbor_id"], l["signal_group"]) for l in m["lanes"]}
    scene = st.Scene(
        scene_id=meta["scene_id"], intersection_id=meta["intersection_id"], geometry=meta["geometry"], dt=meta["dt"],
        timestamps=arr["timestamps"].astype(np.float64), agent_ids=arr["agent_ids"],
        agent_types=arr["agent_types"].astype(np.int8), states=arr["states"], valid=arr["valid"] > 0.5,
        light_positions=arr["light_positions"], light_directions=arr["light_directions"].astype(np.int8),
        light_lane_ids=meta["light_lane_ids"], light_colors=arr["light_colors"].astype(np.int8),
        light_remaining=arr["light_remaining"],
        map=st.MapData(lanes=lanes, center=np.asarray(m["center"], np.float32), diameter=m["diameter"]),
        history_steps=meta["history_steps"], future_steps=meta["future_steps"])
    scene.validate()
    return scene


def write_golden(net, scenes: List[st.Scene], sizes: Sizes, geo: Geometry, folder: Path) -> List[dict]:
    """Per scene: raw scene, preprocessed inputs (rows past stored_rows are zero) and outputs."""
    index = []
    for i, scene in enumerate(tqdm(scenes, desc="golden", leave=False)):
        sub = folder / f"scene_{i:02d}"
        sub.mkdir(parents=True, exist_ok=True)
        map_file = f"map_{scene.intersection_id}.json"
        if not (folder / map_file).exists():
            write_map_json(scene.map, folder / map_file)
        write_scene_json(scene, sub, f"../{map_file}")
        scene = read_scene(sub)  # the tensors come from exactly what the file holds
        map_t = pp.build_map(scene, sizes, geo)
        frame = pp.build_frame(scene, map_t, sizes, geo)
        inputs = data.graph_inputs(frame, map_t.inputs)
        outputs = torch_outputs(net, inputs)
        rows = int(frame["meta_exists"].sum())
        ort.write_tensors(sub, _trim(inputs, sizes.n_max, rows), "inputs.json", prefix="in_")
        ort.write_tensors(sub, _trim(outputs, sizes.n_max, rows), "outputs.json", prefix="out_")
        info = {"folder": sub.name, "scene_id": scene.scene_id, "intersection_id": scene.intersection_id,
                "geometry": scene.geometry, "now_step": scene.history_steps - 1, "agents": rows,
                "agents_cut": int(frame["meta_agents_cut"]), "stored_rows": rows,
                "agent_ids": frame["meta_agent_ids"][:rows].tolist()}
        (sub / "info.json").write_text(json.dumps(info, indent=1))
        index.append(info)
    return index


def load_golden_inputs(sub: Path, n_max: int) -> Dict[str, np.ndarray]:
    """Golden inputs with the zero rows past stored_rows restored, in graph order."""
    specs = {s["name"]: s for s in json.loads((sub / "inputs.json").read_text())}
    raw = ort.read_tensors(sub, "inputs.json")
    return {n: _pad_rows(raw[n], n_max) if n in ROW_TENSORS else raw[n] for n in pp.GRAPH_INPUTS if n in specs}


def _pad_rows(a: np.ndarray, n_max: int) -> np.ndarray:
    out = np.zeros((n_max,) + a.shape[1:], a.dtype)
    out[: a.shape[0]] = a
    return out


def write_calibration(scenes: List[st.Scene], sizes: Sizes, geo: Geometry, path: Path, count: int,
                      every: int = 1) -> dict:
    """At least `count` frames of graph inputs for int8 calibration, rows trimmed to present agents.
    every > 1: `scenes` are already the split's every-th windows (spread over every recording)."""
    cache = data.MapCache(sizes, geo, rasters=False)
    frames, refs = [], []
    total = len(scenes) * every
    step = 1 if every > 1 else max(1, len(scenes) // count)  # spread over every recording of the split
    picked = scenes[::step] if total >= count else scenes
    stride = 0 if total >= count else 5  # a small split gives several "now" steps per window
    for scene in picked:
        map_t, _ = cache.get(scene)
        for now in data.now_steps(scene, sizes, stride=stride):
            if not scene.valid[:, now].any():
                continue
            frame = pp.build_frame(scene, map_t, sizes, geo, now=now)
            rows = int(frame["meta_exists"].sum())
            frames.append((rows, _trim(data.graph_inputs(frame, map_t.inputs), sizes.n_max, rows)))
            refs.append(f"{scene.scene_id}@{now}")
            if len(frames) >= count:
                break
        if len(frames) >= count:
            break
    arrays = {"rows": np.array([r for r, _ in frames], np.int64), "refs": np.array(refs)}
    for name in pp.GRAPH_INPUTS_FRAME:
        a = np.concatenate([f[name] if name in ROW_TENSORS else f[name][None] for _, f in frames])
        # Ranges, not bits, matter for calibration: half-size storage keeps the file a few MB.
        arrays[name] = a.astype(np.float16) if a.dtype == np.float32 else a.astype(np.int16)
    np.savez_compressed(path, **arrays)
    return {"file": path.name, "frames": len(frames), "format": "numpy .npz: `rows` [F] present agents per frame; "
            "each per-agent input concatenated over frames along axis 0 (pad each frame to N_max with zero rows); "
            "light_time/light_mask stacked [F, ...]; stored as float16 / int16, cast back to the card's float32 / "
            "int64; `refs` names each frame's scene window; static inputs come from that window's intersection "
            "(preprocess.build_map)"}


def build_card(net, sizes: Sizes, geo: Geometry, ckpt: dict, ops: Dict[str, int], example: Dict[str, np.ndarray],
               outputs: Dict[str, np.ndarray], onnx_path: Path, report: dict | None, golden: list, calib: dict) -> dict:
    specs = input_specs(geo)
    inputs = []
    in_graph = [v.name for v in onnx.load(str(onnx_path)).graph.input]
    if in_graph != pp.GRAPH_INPUTS:
        raise ValueError(f"exported graph inputs {in_graph} differ from {pp.GRAPH_INPUTS}")
    for name in in_graph:
        a = example[name]
        s = specs[name]
        inputs.append({"name": name, "shape": list(a.shape), "dtype": str(a.dtype), "static": s["static"],
                       "meaning": s["meaning"], "features": s["features"], "normalization": s["normalization"]})
    outs = []
    for name in OUTPUT_NAMES:
        meaning, feats = OUTPUT_SPECS[name]
        a = outputs[name]
        outs.append({"name": name, "shape": list(a.shape), "dtype": str(a.dtype), "static": False,
                     "meaning": meaning, "features": feats, "normalization": "none"})
    card = {
        "name": NAME, "version": VERSION, "opset": OPSET, "onnx_file": onnx_path.name, "onnx_sha256": _sha256(onnx_path),
        "sizes": {"N_max": sizes.n_max, "T_h": sizes.t_h, "T_f": sizes.t_f, "K": sizes.k, "k_agents": sizes.k_agents,
                  "k_lanes": sizes.k_lanes, "L_max": sizes.l_max, "lanes_count": sizes.m_max,
                  "k_lane_lane": sizes.k_lane_lane, "hidden": sizes.hidden, "heads": sizes.heads,
                  "iterations": sizes.iterations, "agent_features": len(AGENT_FEATURES),
                  "edge_features": len(EDGE_FEATURES), "lane_features": len(LANE_FEATURES),
                  "basis_degree": sizes.basis_degree, "lane_topology_slots": sizes.topology_slots},
        "decoder": (f"each mode a degree-{sizes.basis_degree} Bernstein curve from the present position and velocity "
                    "(agent_feat at now), evaluated at the T_f steps by a constant basis matrix (MatMul); outputs are "
                    "the same T_f points" if sizes.basis_degree else "T_f points per mode directly"),
        "mode_slots": ("per agent by its own score (slot k = the agent's k-th most likely strategy, paper Eq. 8-10); "
                       "mode_order gives the slots' order by scene probability" if ckpt["switches"].get("sort_modes")
                       else "slot k = maneuver interval k for every agent"),
        "t_omega_s": {"value": geo.t_omega_s, "longest_cycle_of_training_data_s": ckpt.get("longest_cycle_s")},
        "radius_m": geo.radius_m, "lane_radius_m": geo.lane_radius_m, "dt_s": geo.dt_s,
        "constants": asdict(geo),
        "maneuver_intervals": "K intervals on 5 s endpoint displacement: [0,1), [1,D/(K-2)), ..., [D, inf) m, D the "
                              f"intersection diameter from the map; e.g. D=40: {mode_bounds(40.0, sizes.k)}",
        "preprocessing": "model/PREPROCESSING.md",
        "agent_order": "present agents (valid now) sorted by track id; beyond N_max the N_max nearest the map centre "
                       "stay (ties by lower scene index), the rest are counted as cut",
        "inputs": inputs, "outputs": outs,
        "ops": ops, "parameters": parameter_count(net),
        "switches": ckpt["switches"],
        "training": {"data": ckpt.get("data"), "dataset": _dataset_summary(ckpt.get("data")),
                     "scenes": ckpt.get("train_scenes"), "samples": ckpt.get("train_samples"),
                     "epochs": ckpt.get("epoch"), "steps": ckpt.get("step"),
                     "wall_time_s": round(float(ckpt.get("elapsed_s", 0.0)), 1), "processes": ckpt.get("world", 1),
                     "init_from": _init_summary(ckpt.get("init_from"))},
        "metrics": report.get("summary") if report else None,
        "golden": {"folder": "golden", "scenes": golden,
                   "format": "per scene: scene.json + scene_*.bin (raw scene; its map in the shared map_<intersection>.json), inputs.json + in_*.bin, outputs.json + "
                             "out_*.bin; raw little-endian, manifests [{name, dtype, shape, file}]; tensors with N_max "
                             "rows store only the first stored_rows rows (inputs: the rest are zero; outputs: the rest "
                             "are padding and not compared)"},
        "calibration": calib,
    }
    return card


def _init_summary(init: dict | None) -> dict | None:
    """The run the committed one started from (train --init); its steps and time are in the totals."""
    if not init:
        return None
    # No dataset summary: the folder at that path may hold another build by now.
    return {"data": init.get("data"), "scenes": init.get("train_scenes"), "steps": init.get("step"),
            "wall_time_s": round(float(init.get("elapsed_s") or 0.0), 1)}


def _dataset_summary(spec) -> dict | None:
    """What build_dataset.py says it built (dataset.json beside the splits), if anything."""
    path = Path(str(spec)) / "dataset.json"
    if not path.exists():
        return None
    d = json.loads(path.read_text())
    splits = json.loads((path.parent / "splits.json").read_text()) if (path.parent / "splits.json").exists() else {}
    return {"generator": "sim/i2xsim/build_dataset.py (SUMO)", "seed": d.get("seed"), "variants": d.get("variants"),
            "duration_s": d.get("duration_s"), "recordings": len(d.get("recordings", [])),
            "windows_50+50": d.get("windows", {}).get("50+50"),
            "held_out_intersections": splits.get("held_out_intersections"),
            "geometries": d.get("geometries")}


def add_arguments(p) -> None:
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--data", required=True, help="scene folder (its test split gives golden scenes) or synthetic:N")
    p.add_argument("--out", required=True, help="model folder, e.g. models/i2xtraj-rt")
    p.add_argument("--golden", type=int, default=8)
    p.add_argument("--calibration", type=int, default=256)
    p.add_argument("--skip-ort", action="store_true", help="do not cross-check with ONNX Runtime")
    p.add_argument("--metrics-only", action="store_true",
                   help="only copy OUT/report.json's summary into the existing card (an evaluation that ran beside "
                        "the export); the checkpoint must be the one the card was exported from")


def refresh_metrics(checkpoint: Path, out: Path) -> dict:
    card = json.loads((out / CARD_FILE).read_text())
    report = json.loads((out / "report.json").read_text())
    weights = torch.load(out / WEIGHTS_FILE, map_location="cpu")["model"]
    _, ckpt = load_checkpoint(checkpoint)
    if set(weights) != set(ckpt["model"]) or any(not torch.equal(weights[k], v) for k, v in ckpt["model"].items()):
        raise ValueError(f"{checkpoint} is not the model exported to {out}")
    if Path(report["checkpoint"]).resolve() != checkpoint.resolve():
        raise ValueError(f"{out / 'report.json'} evaluates {report['checkpoint']}, not {checkpoint}")
    card["metrics"] = report["summary"]
    (out / CARD_FILE).write_text(json.dumps(card, indent=1))
    return {"card": str(out / CARD_FILE), "metrics": card["metrics"]}


def run(args) -> dict:
    torch.set_num_threads(1)
    if args.metrics_only:
        return refresh_metrics(Path(args.checkpoint), Path(args.out))
    net, ckpt = load_checkpoint(Path(args.checkpoint))
    sizes, geo = net.sizes, net.geo
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # Held-out intersections first; the val split tops up a small test split.
    test = datasets.load_split(args.data, "test").scenes
    golden_scenes = _pick_golden(test, args.golden)
    if len(golden_scenes) < args.golden:
        val = datasets.load_split(args.data, "val").scenes
        golden_scenes += _pick_golden(val, args.golden - len(golden_scenes))
    if len(golden_scenes) < args.golden:
        raise ValueError(f"only {len(golden_scenes)} usable test scenes for {args.golden} golden files")
    map_t = pp.build_map(golden_scenes[0], sizes, geo)
    frame = pp.build_frame(golden_scenes[0], map_t, sizes, geo)
    example = data.graph_inputs(frame, map_t.inputs)
    torch.save({k: ckpt[k] for k in ckpt if k != "optimizer"}, out / WEIGHTS_FILE)
    onnx_path = out / ONNX_FILE
    ops = export_onnx(net, sizes, example, onnx_path)
    if (out / "golden").exists():
        shutil.rmtree(out / "golden")
    golden = write_golden(net, golden_scenes, sizes, geo, out / "golden")
    # Only the windows write_calibration keeps are cut from the recordings.
    n_train = datasets.split_size(args.data, "train")
    every = max(1, n_train // args.calibration) if n_train >= args.calibration else 1
    calib = write_calibration(datasets.load_split(args.data, "train", every=every).scenes, sizes, geo,
                              out / "calibration.npz", args.calibration, every=every)
    report_path = out / "report.json"
    report = json.loads(report_path.read_text()) if report_path.exists() else None
    card = build_card(net, sizes, geo, ckpt, ops, example, torch_outputs(net, example), onnx_path, report, golden, calib)
    (out / CARD_FILE).write_text(json.dumps(card, indent=1))
    result = {"onnx": str(onnx_path), "ops": ops, "golden": len(golden), "calibration_frames": calib["frames"]}
    if not args.skip_ort and ort.available():
        result["ort_vs_torch"] = max_ort_diff(out, sizes)
        card["ort_vs_torch_golden"] = result["ort_vs_torch"]
        (out / CARD_FILE).write_text(json.dumps(card, indent=1))
    return result


def _pick_golden(scenes: List[st.Scene], count: int) -> List[st.Scene]:
    """Distinct scenes with agents now, round-robin over geometries; within one,
    the fewest agents first (keeps the committed files a few MB)."""
    usable = [s for s in scenes if s.valid[:, s.history_steps - 1].sum() >= 2]
    by_geo: Dict[str, List[st.Scene]] = {}
    for s in sorted(usable, key=lambda s: (int(s.valid[:, s.history_steps - 1].sum()), s.scene_id)):
        by_geo.setdefault(s.geometry, []).append(s)
    picked: List[st.Scene] = []
    while len(picked) < count and any(by_geo.values()):
        for g in sorted(by_geo):
            if by_geo[g] and len(picked) < count:
                picked.append(by_geo[g].pop(0))
    return picked


def ensure_ort() -> None:
    """Installs ONNX Runtime with scripts/install-ort.sh (idempotent) when it is missing."""
    import subprocess
    subprocess.run(["bash", str(ort.REPO / "scripts" / "install-ort.sh")], check=True, stdin=subprocess.DEVNULL)


PARITY_ATOL = 1e-5
# Two float32 runtimes sum in different orders: a 50 m position differs by a few
# ulp (3.8e-6 each). The relative part scales with the tensor's largest value, as a
# map-frame coordinate near 0 carries the rounding of the ~50 m terms it sums.
PARITY_RTOL = 1e-6


def parity_excess(got: np.ndarray, ref: np.ndarray) -> float:
    """How far max |got - ref| exceeds 1e-5 + 1e-6 max |ref|; <= 0 passes."""
    g, r = got.astype(np.float64), ref.astype(np.float64)
    scale = float(np.abs(r).max()) if r.size else 0.0
    return float(np.abs(g - r).max() - (PARITY_ATOL + PARITY_RTOL * scale)) if r.size else -PARITY_ATOL


def max_ort_diff(model_dir: Path, sizes: Sizes) -> dict:
    """Largest |ORT - torch| over the golden scenes' stored output rows, per output,
    and the largest excess over the parity bound (<= 0: all within it)."""
    worst: Dict[str, float] = {}
    excess = -np.inf
    for sub in sorted((model_dir / "golden").glob("scene_*")):
        inputs = load_golden_inputs(sub, sizes.n_max)
        got = ort.run(model_dir / ONNX_FILE, inputs)
        want = ort.read_tensors(sub, "outputs.json")
        for name, ref in want.items():
            g = got[name][: ref.shape[0]] if name in ROW_TENSORS else got[name]
            worst[name] = max(worst.get(name, 0.0), float(np.abs(g.astype(np.float64) - ref.astype(np.float64)).max()))
            excess = max(excess, parity_excess(g, ref))
    return {"max_abs_diff": worst, "excess_over_bound": float(excess), "bound": "1e-5 + 1e-6 max|torch| per tensor"}
