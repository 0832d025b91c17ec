"""Post-training calibration of the committed model: quant_params.json + quant_report.{json,md}.

    /usr/bin/python3 -m quant.calibrate --model-dir models/i2xtraj-rt

1. frames: calibration.npz (static inputs rebuilt per intersection, quant.maps), each at the
   smallest generated model size that holds it;
2. ranges: a float run over every frame; per activation max |x| and a percentile; range stability
   from the two interleaved halves of the frames;
3. range method per tensor and dtype: max, p99.99 or p99.9 of |x|, the one with the least
   quantization error on the tensor's own values (measured on the calibration samples); graph
   inputs always max (a clipped input is counted as a saturated input by the model);
4. weight codes: the int8 weights of every MatMul / Gemm rounded by GPTQ (quant.gptq) against
   their inputs on a spread of the frames (--rounding-frames), at the usual per-channel scales;
5. sensitivity: the output error with only that tensor in int8 (weights and the rest float), on a
   spread subset of the frames, as a fraction of the budget (the worst of positions and probabilities);
6. precision: start all int8, promote to int16 the most sensitive tensors, the fewest that bring
   the output error of the whole fake-quantized model (weights included) within 0.9 of the budget
   on the selection subset (bisection on the count, then checked on all frames);
7. report: per tensor its precision, range and float-vs-fake-quant error on all calibration
   frames; the output error; minADE/minFDE/MR/joint deltas on the held-out golden scenes and on
   the sim sample's windows (the only frames here with ground truth).
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one BLAS thread: the same sums, so the same file, every run

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Dict, List  # noqa: E402

import numpy as np  # noqa: E402

from . import params as qparams  # noqa: E402
from . import gptq, scheme, simulate  # noqa: E402
from .frames import Frame  # noqa: E402

RANGE_METHODS = {"max": None, "p99.99": 99.99, "p99.9": 99.9}
REPO = Path(__file__).resolve().parents[1]


def _log(msg: str) -> None:
    print(f"[quant] {msg}", file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------- ranges
def range_choices(stats: simulate.Stats, fixed: float | None, graph_input: bool = False) -> Dict[str, Dict[str, float]]:
    """Per dtype: candidate ranges and their quantization error (RMS, on the sampled |x|). A graph
    input's range is its max |x|: the model's boundary counts every clipped input value as a
    saturated input (a fault), so no value the calibration saw may clip there (a percentile range
    made a bus's length in a held-out golden scene count as one)."""
    if fixed is not None:
        return {d: {"method": "fixed", "range": fixed} for d in ("int8", "int16")}
    a = np.concatenate(stats.samples) if stats.samples else np.zeros(1)
    absmax = float(max(stats.absmax)) if stats.absmax else 0.0
    methods = {"max": None} if graph_input else RANGE_METHODS
    out = {}
    for dtype in ("int8", "int16"):
        best = None
        for method, pct in methods.items():
            r = absmax if pct is None else float(np.percentile(a, pct))
            if r <= 0:
                r = absmax
            s = scheme.scale_of(r, dtype)
            err = float(np.sqrt(np.mean((scheme.fake_quant(a, s, dtype) - a) ** 2)))
            if best is None or err < best["rms_error"] - 1e-15:
                best = {"method": method, "range": r, "rms_error": err}
        out[dtype] = best
    return out


def stability(stats: simulate.Stats) -> Dict[str, float]:
    """max |x| over the even and the odd frames, and their relative difference."""
    am = np.asarray(stats.absmax)
    a, b = float(am[0::2].max()), float(am[1::2].max()) if am.size > 1 else float(am.max())
    return {"absmax_even": a, "absmax_odd": b, "rel_diff": abs(a - b) / max(a, b, 1e-30)}


def make_plan(acts: List[str], choices, dtype_of: Dict[str, str], codes=None) -> simulate.Plan:
    return simulate.Plan({n: dtype_of[n] for n in acts},
                         {n: scheme.scale_of(choices[n][dtype_of[n]]["range"], dtype_of[n]) for n in acts},
                         dict(codes or {}))


# ----------------------------------------------------------------------------- error measurement
class Scorer:
    """Output error of a plan on a fixed set of frames (float references computed once)."""

    def __init__(self, graph, tensors, frames: List[Frame]):
        self.graph, self.tensors, self.frames = graph, tensors, frames
        self.refs = [simulate.run_float(graph, f) for f in frames]
        self.order = scheme.agent_mode_order(graph)  # the per-agent mode sort's indices, if any

    def isolated_error(self, plan: simulate.Plan, name: str) -> Dict[str, float]:
        """Only `name` quantized, weights float: only what depends on it is run again."""
        again = self.graph.downstream(name)
        errs = []
        for ref, f in zip(self.refs, self.frames):
            start = {k: v for k, v in ref.items() if k not in again and k not in self.graph.inputs}
            out = simulate.run_quantized(self.graph, plan, f, only={name}, start=start)
            errs.append(simulate.output_error(ref, out, f.agents, self.order))
        return simulate.mean_error(errs, [f.agents for f in self.frames])

    def error(self, plan: simulate.Plan, only=None, quantize_weights: bool = True) -> Dict[str, float]:
        g = simulate.quantized_graph(self.graph, self.tensors, plan)[0] if quantize_weights else self.graph
        errs = [simulate.output_error(r, simulate.run_quantized(g, plan, f, only), f.agents, self.order)
                for r, f in zip(self.refs, self.frames)]
        return simulate.mean_error(errs, [f.agents for f in self.frames])


def cost(err: Dict[str, float], budget: Dict[str, float]) -> float:
    """An error as a fraction of its budget, the worst of its parts (positions and probabilities)."""
    return max(err[k] / v for k, v in budget.items())


# The promotion aims at this fraction of the budget on the selection frames (promotion_target), so
# that frames it has not seen stay within the whole budget: with the issue-16 model the selection's
# 0.0295 m met 0.03 m and the golden scenes gave 0.0332 m.
SELECTION_MARGIN = 0.9


def within(err: Dict[str, float], budget: Dict[str, float]) -> bool:
    return all(err[k] <= v for k, v in budget.items())


def spread(frames: List[Frame], count: int, offset: int) -> List[Frame]:
    """`count` frames spread evenly over the set (the set is ordered by recording)."""
    if count >= len(frames):
        return list(frames)
    idx = np.linspace(0, len(frames) - 1, count).round().astype(int)
    return [frames[(i + offset) % len(frames)] for i in idx]


def sensitivities(scorer: Scorer, acts: List[str], choices) -> Dict[str, Dict[str, float]]:
    """Output error with only that tensor int8 (weights float): what its int8 costs."""
    plan = make_plan(acts, choices, {n: "int8" for n in acts})
    out = {}
    t0 = time.time()
    for i, name in enumerate(acts):
        out[name] = scorer.isolated_error(plan, name)
        if i % 25 == 0:
            _log(f"sensitivity {i}/{len(acts)} ({time.time() - t0:.0f} s)")
    return out


def promotion_target(budget: Dict[str, float], floor: Dict[str, float]) -> Dict[str, float]:
    """The error the promotion aims at on the selection frames, per part of the budget:
    SELECTION_MARGIN of it, so that frames the selection has not seen (the held-out golden scenes,
    quant_test) stay within the whole budget; where the floor (every activation int16: the int8
    weights' own error) is already over that, no promotion can meet it, and promoting every
    activation would buy nothing there: that part aims at the floor plus half its margin (the
    report says so, and the golden check against the whole budget will fail)."""
    out = {}
    for k, v in budget.items():
        aim = SELECTION_MARGIN * v
        out[k] = aim if floor[k] <= aim else floor[k] + 0.5 * aim
    return out


def promote(scorer: Scorer, acts: List[str], choices, order: List[str], budget, codes) -> tuple[int, list, dict]:
    """The fewest of `order` (most sensitive first) to promote to int16 so that the whole model
    (weights with their codes) is within promotion_target: bisection on the count (the error
    falls as more tensors are promoted). Returns the count, the trace and the target."""
    trace = []

    def err_at(k):
        dtypes = {n: "int8" for n in acts}
        dtypes.update({n: "int16" for n in order[:k]})
        e = scorer.error(make_plan(acts, choices, dtypes, codes))
        trace.append({"promoted": k, **e})
        _log(f"{k} tensors int16: {e}")
        return e

    target = promotion_target(budget, err_at(len(order)))
    lo, hi = 0, len(order)
    if within(err_at(lo), target):
        return 0, trace, target
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if within(err_at(mid), target):
            hi = mid
        else:
            lo = mid
    return hi, trace, target


# ----------------------------------------------------------------------------- final measurements
def layer_errors(graph, tensors, plan, frames: List[Frame]) -> tuple[Dict[str, dict], Dict[str, float]]:
    """Per activation, float vs the whole fake-quantized model over the frames: relative RMS error
    and worst absolute error; and the output error."""
    qg = simulate.quantized_graph(graph, tensors, plan)[0]
    acc: Dict[str, list] = {n: [0.0, 0.0, 0.0] for n in plan.dtype}  # sum err^2, sum ref^2, max |err|
    errs = []
    for f in frames:
        ref = simulate.run_float(graph, f)
        out = simulate.run_quantized(qg, plan, f)
        for n in plan.dtype:
            d = out[n].astype(np.float64) - ref[n]
            a = acc[n]
            a[0] += float((d * d).sum())
            a[1] += float((ref[n].astype(np.float64) ** 2).sum())
            a[2] = max(a[2], float(np.abs(d).max()) if d.size else 0.0)
        errs.append(simulate.output_error(ref, out, f.agents, scheme.agent_mode_order(graph)))
    layers = {n: {"rel_rms_error": float(np.sqrt(a[0] / a[1])) if a[1] > 0 else 0.0, "max_abs_error": a[2]}
              for n, a in acc.items()}
    return layers, simulate.mean_error(errs, [f.agents for f in frames])


METRICS = ["minADE", "minFDE", "MR", "minJointADE", "minJointFDE", "minJointMR"]


def metric_deltas(graph, tensors, plan, frames: List[Frame], qgraph=None) -> Dict[str, dict]:
    """Float and fake-quantized metrics against ground truth, and their difference."""
    from i2xtraj import metrics

    qg = qgraph if qgraph is not None else simulate.quantized_graph(graph, tensors, plan)[0]
    acc_f, acc_q = metrics.Accumulator(), metrics.Accumulator()
    for f in frames:
        fl = graph.run(f.inputs, rows=f.size)
        q = simulate.run_quantized(qg, plan, f)
        acc_f.add_scene(fl["traj_map"][:f.agents], f.target, f.scored)
        acc_q.add_scene(q["traj_map"][:f.agents], f.target, f.scored)
    rf, rq = acc_f.result(), acc_q.result()
    out = {"agents": rf["agents"], "scenes": rf["scenes"]}
    for k in METRICS:
        rel = (rq[k] - rf[k]) / rf[k] if rf[k] else 0.0
        out[k] = {"float": rf[k], "fake_quant": rq[k], "delta": rq[k] - rf[k], "relative": rel}
    return out


# ----------------------------------------------------------------------------- main
def parse_args(argv):
    p = argparse.ArgumentParser(prog="python3 -m quant.calibrate", description=__doc__.split("\n")[0])
    p.add_argument("--model-dir", type=Path, default=REPO / "models" / "i2xtraj-rt")
    p.add_argument("--out-dir", type=Path, default=None, help="where the files go (default: the model dir)")
    p.add_argument("--frames", type=int, default=0, help="use only this many calibration frames, spread (0: all)")
    p.add_argument("--sensitivity-frames", type=int, default=8)
    p.add_argument("--selection-frames", type=int, default=16)
    p.add_argument("--rounding-frames", type=int, default=64,
                   help="frames whose inputs weigh the weights' rounding errors (quant.gptq)")
    p.add_argument("--budget-pos-m", type=float, default=0.03,
                   help="mean position error (m) of the fake-quantized model vs float, every mode and step")
    p.add_argument("--budget-final-m", type=float, default=0.06, help="the same at the last step")
    p.add_argument("--budget-prob", type=float, default=0.05, help="worst absolute error of a mode probability")
    p.add_argument("--extra-data", default=str(REPO / "sim" / "sample"),
                   help="a sim recordings folder scored with ground truth in the report ('' for none)")
    p.add_argument("--cache-dir", type=Path, default=REPO / ".cache" / "quant-maps")
    p.add_argument("--no-report", action="store_true", help="write quant_params.json only (tests)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    out_dir = args.out_dir or args.model_dir
    result = calibrate(args)
    out_dir.mkdir(parents=True, exist_ok=True)
    qparams.write(out_dir / qparams.PARAMS_FILE, result["params"])
    _log(f"wrote {out_dir / qparams.PARAMS_FILE}")
    if not args.no_report:
        from . import report
        report.write(out_dir, result["report"])
        _log(f"wrote {out_dir / report.REPORT_JSON} and {report.REPORT_MD}")
    return 0


def calibrate(args) -> dict:
    from i2xtraj import preprocess as pp

    from . import frames as fr_mod
    from . import maps, onnx_exec

    card = json.loads((args.model_dir / "model_card.json").read_text())
    onnx_path = args.model_dir / card["onnx_file"]
    sha = qparams.sha256(onnx_path)
    if sha != card["onnx_sha256"]:
        raise ValueError(f"{onnx_path}: SHA-256 {sha} differs from the card's onnx_sha256 {card['onnx_sha256']}")
    n_max = card["sizes"]["N_max"]
    graph = onnx_exec.load(onnx_path, n_max)
    tensors = scheme.classify(graph, pp.GRAPH_INPUTS_STATIC)
    acts = simulate.activations(tensors)

    t0 = time.time()
    total = card["calibration"]["frames"]
    pick = spread(list(range(total)), args.frames, 0) if args.frames else None
    frames, provenance = fr_mod.calibration_frames(args.model_dir / card["calibration"]["file"], n_max,
                                                   maps.Resolver(args.cache_dir), pick=pick)
    _log(f"{len(frames)} frames ({time.time() - t0:.0f} s); collecting ranges")
    stats = simulate.collect(graph, tensors, frames)
    def at_boundary(n):  # quantized from the float graph input (itself or a Slice of the pose)
        src = graph.producer[n].inputs[0] if n in graph.producer else None
        return tensors[n].op == "input" or (src in tensors and tensors[src].kind == "boundary")

    choices = {n: range_choices(stats[n], tensors[n].fixed_range, at_boundary(n)) for n in acts}

    _log(f"weight codes (GPTQ) from {min(len(frames), args.rounding_frames)} frames")
    codes = gptq.weight_codes(graph, tensors, spread(frames, args.rounding_frames, 5))

    _log(f"sensitivity of {len(acts)} activations")
    # The cheapest frames (the smallest model size) for the per-tensor runs: they only order the
    # tensors; the selection frames (every size) decide how many become int16.
    small = [f for f in frames if f.size == min(f.size for f in frames)]
    sens = sensitivities(Scorer(graph, tensors, spread(small, args.sensitivity_frames, 1)), acts, choices)
    budget = {"pos_mean_m": args.budget_pos_m, "final_mean_m": args.budget_final_m, "prob_max": args.budget_prob}
    order = sorted(acts, key=lambda n: (-cost(sens[n], budget), n))
    selection = Scorer(graph, tensors, spread(frames, args.selection_frames, 2))
    count, trace, target = promote(selection, acts, choices, order, budget, codes)
    if any(target[k] > SELECTION_MARGIN * v for k, v in budget.items()):
        _log(f"the int8 weights alone exceed {SELECTION_MARGIN} of the budget {budget}: the promotion aimed at {target}")
    dtypes = {n: "int8" for n in acts}
    dtypes.update({n: "int16" for n in order[:count]})
    plan = make_plan(acts, choices, dtypes, codes)
    _, weight_params = simulate.quantized_graph(graph, tensors, plan)
    params = qparams.build(card, sha, graph, tensors, plan, choices, stats, weight_params, provenance,
                           {"frames": len(frames), "budget": budget, "promotion_target": target,
                            "weight_rounding": {"method": "gptq", "frames": min(len(frames), args.rounding_frames),
                                                "damping": gptq.DAMPING, "weights": len(codes)},
                            "promoted": order[:count],
                            "sensitivity_frames": args.sensitivity_frames, "selection_frames": args.selection_frames})
    result = {"params": params}
    if args.no_report:
        return result

    _log("final check on every calibration frame")
    layers, out_err = layer_errors(graph, tensors, plan, frames)
    all_int8 = selection.error(make_plan(acts, choices, {n: "int8" for n in acts}, codes))
    weights_only = selection.error(plan, only=set())
    nearest_only = selection.error(make_plan(acts, choices, dtypes), only=set())
    golden = fr_mod.golden_frames(args.model_dir / card["golden"]["folder"])
    scored = {"golden (held-out intersections)": metric_deltas(graph, tensors, plan, golden)}
    if args.extra_data and Path(args.extra_data).is_dir():
        extra = fr_mod.recording_frames(Path(args.extra_data), stride=10)
        scored[f"{Path(args.extra_data).name} windows (stride 10)"] = metric_deltas(graph, tensors, plan, extra)
    golden_err = Scorer(graph, tensors, golden).error(plan)
    result["report"] = {
        "params": params, "sensitivity": sens, "order": order, "trace": trace, "layers": layers,
        "stability": {n: stability(stats[n]) for n in acts}, "choices": choices,
        "output_error": {"calibration frames, chosen precisions": out_err,
                         "selection frames, weights int8 only (activations float)": weights_only,
                         "selection frames, weights int8 rounded to nearest only": nearest_only,
                         "selection frames, every activation int8": all_int8,
                         "golden scenes, chosen precisions": golden_err},
        "metrics": scored, "budget": budget, "promotion_target": target, "frames": len(frames),
        "provenance": provenance,
    }
    return result


if __name__ == "__main__":
    sys.exit(main())
