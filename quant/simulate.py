"""Range collection and fake-quantized runs of the graph over frames (numpy, float32).

A fake-quantized run replaces every weight by its per-channel int8 value (the plan's codes where
it has them, quant.gptq; round-to-nearest otherwise), every bias by its int32
value at input_scale * weight_scale[c], LayerNorm gamma/beta by their int16 values, and every
materialised activation by round(x / scale) saturated to the dtype, times scale. Views, masks and
accumulators pass through (see quant.scheme).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Dict, Iterable, List, Optional

import numpy as np

from . import scheme
from .frames import Frame
from .onnx_exec import Graph

SAMPLES_PER_FRAME = 512  # |x| values kept per tensor and frame for percentiles (seeded, deterministic)


@dataclass
class Stats:
    absmax: List[float] = field(default_factory=list)  # per frame
    lo: float = np.inf
    hi: float = -np.inf
    samples: List[np.ndarray] = field(default_factory=list)

    def add(self, v: np.ndarray, rng: np.random.Generator) -> None:
        a = np.abs(v).ravel()
        self.absmax.append(float(a.max()) if a.size else 0.0)
        if v.size:
            self.lo, self.hi = min(self.lo, float(v.min())), max(self.hi, float(v.max()))
            self.samples.append(a if a.size <= SAMPLES_PER_FRAME else rng.choice(a, SAMPLES_PER_FRAME, replace=False))


def activations(tensors: Dict[str, scheme.Tensor]) -> List[str]:
    return [n for n, t in tensors.items() if t.kind == "activation"]


def collect(graph: Graph, tensors: Dict[str, scheme.Tensor], frames: Iterable[Frame]) -> Dict[str, Stats]:
    """Float run of every frame; per activation its per-frame max |x|, min, max and a sample of |x|."""
    names = set(activations(tensors))
    stats = {n: Stats() for n in names}
    for i, fr in enumerate(frames):
        rng = np.random.default_rng(i)

        def hook(name, v):
            if name in names:
                stats[name].add(v, rng)
            return v

        graph.run(fr.inputs, rows=fr.size, hook=hook)
    return stats


@dataclass
class Plan:
    """Per activation its dtype and scale (views share their root's); per coded weight its int8
    codes (quant.gptq)."""
    dtype: Dict[str, str]
    scale: Dict[str, float]
    weight_codes: Dict[str, np.ndarray] = field(default_factory=dict)


def quantized_graph(graph: Graph, tensors: Dict[str, scheme.Tensor], plan: Plan) -> tuple[Graph, Dict[str, dict]]:
    """The graph with weights, biases and LayerNorm parameters replaced by their quantized values,
    and the parameters (scales) used."""
    consts = dict(graph.constants)
    params: Dict[str, dict] = {}
    for name, t in tensors.items():
        if t.kind == "weight":
            codes = plan.weight_codes.get(name)
            consts[name], s = scheme.quantize_weight(graph.constants[name], t.axis, codes)
            params[name] = {"scales": s} if codes is None else {"scales": s, "codes": codes}
    for name, t in tensors.items():
        if t.kind == "bias":
            in_scale = plan.scale[scheme.root(tensors, t.input)]
            s = in_scale * params[t.weight]["scales"]
            consts[name] = scheme.fake_quant(graph.constants[name], s, "int32")
            params[name] = {"scales": s}
        elif t.kind in ("norm_weight", "norm_bias"):
            s = scheme.scale_of(float(np.abs(graph.constants[name]).max()), "int16")
            consts[name] = scheme.fake_quant(graph.constants[name], s, "int16")
            params[name] = {"scale": s}
    return dataclasses.replace(graph, constants=consts, producer={}, consumers={}), params


def run_quantized(qgraph: Graph, plan: Plan, frame: Frame, only: Optional[set] = None,
                  start: Optional[Dict[str, np.ndarray]] = None) -> Dict[str, np.ndarray]:
    """One frame through the fake-quantized graph; `only`: quantize just these activations."""
    def hook(name, v):
        dtype = plan.dtype.get(name)
        if dtype is None or (only is not None and name not in only):
            return v
        return scheme.fake_quant(v, plan.scale[name], dtype)

    return qgraph.run(frame.inputs, rows=frame.size, hook=hook, keep=True, start=start)


def run_float(graph: Graph, frame: Frame) -> Dict[str, np.ndarray]:
    return graph.run(frame.inputs, rows=frame.size, keep=True)


def interval_order(out: Dict[str, np.ndarray], name: str, agents: int, agent_order: Optional[str] = None) -> np.ndarray:
    """An output sorted by scene mode (axis 1) back in maneuver-interval order (undoing the Gather by
    mode_order), so that a swap of two nearly equal scene probabilities is not scored as metres. With
    the per-agent mode sort (`agent_order`: its TopK indices in `out`), scene slot j of agent n holds
    its interval agent_order[n, mode_order[j]]: undone too, so that a swap of two nearly equal
    strategies of one agent is not scored as metres either."""
    v = out[name][:agents]
    back = np.empty_like(v)
    if agent_order is None:
        back[:, out["mode_order"]] = v
    else:
        interval = out[agent_order][:agents][:, out["mode_order"]]  # [N, K]
        back[np.arange(agents)[:, None], interval] = v
    return back


def output_error(ref: Dict[str, np.ndarray], out: Dict[str, np.ndarray], agents: int,
                 agent_order: Optional[str] = None) -> Dict[str, float]:
    """The graph's outputs, fake-quantized vs float, over the present agents, every mode (interval
    order) and step: traj_map position error in metres (mean, mean at the last step, worst) and the
    worst absolute difference of a mode probability (agent_probs, scene_probs)."""
    if agents == 0:
        return {"pos_mean_m": 0.0, "final_mean_m": 0.0, "pos_max_m": 0.0, "prob_max": 0.0}
    a = agent_order
    d = np.linalg.norm(interval_order(out, "traj_map", agents, a) - interval_order(ref, "traj_map", agents, a), axis=-1)
    p = np.abs(interval_order(out, "agent_probs", agents, a) - interval_order(ref, "agent_probs", agents, a))
    sp = np.abs(out["scene_probs"][np.argsort(out["mode_order"])] - ref["scene_probs"][np.argsort(ref["mode_order"])])
    return {"pos_mean_m": float(d.mean()), "final_mean_m": float(d[..., -1].mean()), "pos_max_m": float(d.max()),
            "prob_max": float(max(p.max(), sp.max()))}


def mean_error(errors: List[Dict[str, float]], weights: List[int]) -> Dict[str, float]:
    """Agent-weighted means of the mean errors, the worst of the maxima."""
    w = np.asarray(weights, float)
    out = {}
    for k in errors[0]:
        v = np.array([e[k] for e in errors])
        out[k] = float(v.max()) if k.endswith("max") or k.endswith("max_m") else float((v * w).sum() / w.sum())
    return out


def from_params(graph: Graph, params: dict) -> tuple[Graph, Plan]:
    """The fake-quantized graph and plan exactly as a parameter file says (its own scales): what a
    consumer of the file would compute, up to the integer kernels' rounding."""
    entries = params["tensors"]
    from .params import decode_codes

    plan = Plan({n: e["dtype"] for n, e in entries.items() if e["kind"] == "activation"},
                {n: e["scale"] for n, e in entries.items() if e["kind"] == "activation"})
    consts = dict(graph.constants)
    for name, e in entries.items():
        if e["kind"] == "weight":
            w = graph.constants[name]
            if "codes" in e:  # the file's own scales, not recomputed from the weight
                codes = decode_codes(e["codes"], w.shape, name)
                plan.weight_codes[name] = codes
                consts[name] = scheme.dequantize(codes, np.asarray(e["scales"]), e["axis"])
            else:
                consts[name] = scheme.fake_quant(
                    w, scheme.per_channel(e["scales"], w.ndim, e["axis"]), "int8")
        elif e["kind"] == "bias":
            consts[name] = scheme.fake_quant(graph.constants[name], np.asarray(e["scales"]), "int32")
        elif e["kind"] in ("norm_weight", "norm_bias"):
            consts[name] = scheme.fake_quant(graph.constants[name], e["scale"], e["dtype"])
    return dataclasses.replace(graph, constants=consts, producer={}, consumers={}), plan
