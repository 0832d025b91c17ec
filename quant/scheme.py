"""What each tensor of the ONNX graph is to the fixed-point model, and the quantization arithmetic.

Conventions shared with the integer kernels (issue 19): symmetric, zero point 0 everywhere;
weights int8 per output channel; biases int32 at scale input_scale * weight_scale[c]; activations
per tensor int8 (scale = range / 127) or int16 (range / 32767); codes -128 / -32768 are never
produced. The generator turns these float scales into Q31 multipliers and shifts.

Kinds (every float tensor of the graph gets one):
  activation   materialised by a kernel: calibrated range, int8 or int16 chosen by measured error
  view         same codes and scale as `source` (Reshape, Squeeze, Unsqueeze, Transpose, Slice,
               Gather of rows, TopK values, the additive -1e9 mask and 0/1 mask products, which the
               kernels apply as selects)
  accumulator  int32 inside a fused kernel, never materialised (MatMul before its bias Add, the
               bias Add before a fused Relu/LeakyRelu, the probability x value products before the
               attention's ReduceSum); scale = product of its operands' scales
  boundary     a graph input read only through Slices (agent_pose: x, y in metres beside cos, sin):
               each slice is quantized from the float input at the boundary with its own scale
  mask         computed from the *_mask inputs and constants only: exact 0/1 flags, counts or the
               additive -1e9 mask; not quantized
  weight       int8 per output channel (axis given)
  bias         int32, scale input_scale * weight_scale[c]
  norm_weight / norm_bias   LayerNormalization gamma / beta: int16 per tensor (range / 32767)
  constant     other float constants (scalars such as the output scale 10, the light-time
               divisors): kept as float for the generator to fold into multipliers
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from .onnx_exec import Graph, Node

QMAX = {"int8": 127, "int16": 32767, "int32": 2**31 - 1}
F32 = np.float32
VIEW_OPS = {"Reshape", "Squeeze", "Unsqueeze", "Transpose", "Identity", "Slice", "Gather"}
FUSED_ACTIVATIONS = {"Relu", "LeakyRelu"}
FIXED_RANGE = {"Softmax": 1.0, "Sin": 1.0}  # outputs bounded by the operator itself


@dataclass
class Tensor:
    name: str
    kind: str
    op: str  # producer op ("input" for a graph input, "constant")
    stage: str = "run"  # "init" when it depends on static inputs and constants only (runs in init())
    source: Optional[str] = None  # view: the tensor whose codes it shares
    axis: Optional[int] = None  # weight: output-channel axis
    weight: Optional[str] = None  # bias: its weight
    input: Optional[str] = None  # bias / weight: the activation multiplied by the weight
    fixed_range: Optional[float] = None
    consumers: List[str] = field(default_factory=list)


def classify(graph: Graph, static_inputs: List[str]) -> Dict[str, Tensor]:
    """Every float tensor of the graph (inputs, node outputs, float constants) with its kind."""
    t: Dict[str, Tensor] = {}
    const = graph.constants
    is_float_const = {n for n, v in const.items() if v.dtype == F32}
    stage = {n: "init" for n in static_inputs}
    for name in graph.float_inputs:
        kind = "mask" if name.endswith("_mask") else "activation"
        users = graph.consumers.get(name, [])
        if kind == "activation" and users and all(u.op == "Slice" for u in users):
            kind = "boundary"  # only sliced (agent_pose: metres and cos/sin): each slice has its own scale
        t[name] = Tensor(name, kind, "input", "init" if name in static_inputs else "run")

    def is_mask(n):
        return n in t and t[n].kind == "mask"

    def is_const(n):
        return n in const

    # Weights, biases and LayerNorm parameters first: they decide what their neighbours are.
    for node in graph.nodes:
        if node.op == "MatMul" and is_const(node.inputs[0]) and const[node.inputs[0]].ndim == 2 \
                and node.inputs[0] in is_float_const:
            # A constant on the left (the smooth decoder's basis [T_f, n-1] times the control
            # points): int8 per output row, as i2x-codegen's weight after it swaps the operands.
            t.setdefault(node.inputs[0], Tensor(node.inputs[0], "weight", "constant", "init", axis=0,
                                                input=node.inputs[1]))
        elif node.op == "MatMul" and is_const(node.inputs[1]) and const[node.inputs[1]].ndim == 2:
            t.setdefault(node.inputs[1], Tensor(node.inputs[1], "weight", "constant", "init", axis=1,
                                                input=node.inputs[0]))
        elif node.op == "Gemm" and is_const(node.inputs[1]):
            axis = 0 if node.attrs.get("transB", 0) else 1
            t[node.inputs[1]] = Tensor(node.inputs[1], "weight", "constant", "init", axis=axis, input=node.inputs[0])
            if len(node.inputs) > 2 and node.inputs[2]:
                t[node.inputs[2]] = Tensor(node.inputs[2], "bias", "constant", "init", weight=node.inputs[1],
                                           input=node.inputs[0])
        elif node.op == "LayerNormalization":
            t[node.inputs[1]] = Tensor(node.inputs[1], "norm_weight", "constant", "init")
            if len(node.inputs) > 2 and node.inputs[2]:
                t[node.inputs[2]] = Tensor(node.inputs[2], "norm_bias", "constant", "init")
    for node in graph.nodes:
        _classify_node(graph, node, t, stage, is_const, is_mask, is_float_const)
    for name, tensor in t.items():
        tensor.consumers = [c.name for c in graph.consumers.get(name, [])]
    return t


def _matmul_weight(graph: Graph, name: str) -> Optional[str]:
    node = graph.producer.get(name)
    if node is not None and node.op == "MatMul" and node.inputs[1] in graph.constants:
        return node.inputs[1]
    return None


def _classify_node(graph, node: Node, t, stage, is_const, is_mask, is_float_const) -> None:
    out = node.outputs[0]
    float_inputs = [i for i in node.inputs if i and (i in t or i in is_float_const)]
    node_stage = "init" if all(stage.get(i) == "init" or is_const(i) for i in node.inputs if i) else "run"
    for o in node.outputs:
        stage[o] = node_stage
    if node.op == "TopK":  # values are a subset of the input; indices are int64
        t[out] = Tensor(out, "view", node.op, node_stage, source=node.inputs[0])
        return
    if node.op == "Equal":  # a bool from integer indices: no float tensor
        return
    if node.op == "Cast" and is_one_hot(graph, out):  # the mode sort's 0/1 permutation: exact
        t[out] = Tensor(out, "mask", node.op, node_stage)
        return
    if node.op == "MatMul" and is_one_hot(graph, node.inputs[0]) and node.inputs[1] in t:
        # A one-hot matrix times an activation picks rows (i2x-codegen makes it a GatherElements).
        src = node.inputs[1]
        kind = "mask" if is_mask(src) else "view"
        t[out] = Tensor(out, kind, node.op, node_stage, source=None if kind == "mask" else src)
        return
    if float_inputs and all(is_const(i) and t.get(i) is None for i in float_inputs):
        t[out] = Tensor(out, "mask", node.op, node_stage)  # constant-derived: folded by the generator
        return
    if node.op in ("ReduceSum", "ReduceMax", "Clip") and is_mask(node.inputs[0]) or \
            float_inputs and all(is_mask(i) or (is_const(i) and i not in t) for i in float_inputs) and \
            any(is_mask(i) for i in float_inputs):
        t[out] = Tensor(out, "mask", node.op, node_stage)
        return
    if node.op == "Slice" and t.get(node.inputs[0]) is not None and t[node.inputs[0]].kind == "boundary":
        t[out] = Tensor(out, "activation", node.op, node_stage)  # quantized from the float input
        return
    if node.op in VIEW_OPS:
        src = node.inputs[0]
        if src not in t and src in is_float_const:
            t[src] = Tensor(src, "constant", "constant", "init")
        if src in t:
            kind = "mask" if is_mask(src) else "view"
            t[out] = Tensor(out, kind, node.op, node_stage, source=None if kind == "mask" else src)
        return
    if node.op in ("Add", "Mul") and len(float_inputs) == 2:
        a, b = node.inputs
        masked = [i for i in (a, b) if is_mask(i) or (is_const(i) and i not in t and _all_zero(graph, i))]
        if len(masked) == 1:  # additive -1e9 / zero mask, or a 0/1 mask product: a select in the kernel
            other = b if masked[0] == a else a
            if masked[0] not in t:
                t[masked[0]] = Tensor(masked[0], "mask", "constant", "init")
            t[out] = Tensor(out, "view", node.op, node_stage, source=other)
            return
    if node.op == "Add":
        bias = [i for i in node.inputs if is_const(i) and graph.constants[i].ndim == 1]
        other = [i for i in node.inputs if i not in bias]
        if len(bias) == 1 and len(other) == 1 and _matmul_weight(graph, other[0]) is not None \
                and len(graph.consumers.get(other[0], [])) == 1:
            weight = _matmul_weight(graph, other[0])
            mm = graph.producer[other[0]]
            t[bias[0]] = Tensor(bias[0], "bias", "constant", "init", weight=weight, input=mm.inputs[0])
            t[other[0]] = Tensor(other[0], "accumulator", "MatMul", stage[other[0]])
            consumers = graph.consumers.get(out, [])
            fused = len(consumers) == 1 and consumers[0].op in FUSED_ACTIVATIONS
            t[out] = Tensor(out, "accumulator" if fused else "activation", node.op, node_stage)
            return
    if node.op == "Mul":
        consumers = graph.consumers.get(out, [])
        if len(consumers) == 1 and consumers[0].op == "ReduceSum":
            t[out] = Tensor(out, "accumulator", node.op, node_stage)
            return
    for i in node.inputs:  # leftover float constants (scalars, divisors)
        if i and i in is_float_const and i not in t:
            t[i] = Tensor(i, "constant", "constant", "init")
    if out not in t:  # a MatMul output already marked an accumulator keeps that
        t[out] = Tensor(out, "activation", node.op, node_stage, fixed_range=FIXED_RANGE.get(node.op))


def is_one_hot(graph: Graph, name: str) -> bool:
    """Cast(Equal(Unsqueeze(indices, -1), arange(K))): each row one 1 (model.py's per-agent mode sort,
    a permutation matrix [N, K, K] from TopK's indices)."""
    cast = graph.producer.get(name)
    if cast is None or cast.op != "Cast":
        return False
    eq = graph.producer.get(cast.inputs[0])
    if eq is None or eq.op != "Equal" or eq.inputs[1] not in graph.constants:
        return False
    k = graph.constants[eq.inputs[1]]
    return k.ndim >= 1 and bool(np.array_equal(k.ravel(), np.arange(k.size))) and eq.inputs[0] not in graph.constants


def agent_mode_order(graph: Graph) -> Optional[str]:
    """The per-agent mode sort's TopK indices [N, K] (slot j of agent n is its interval
    order[n, j]), or None in models without it."""
    for node in graph.nodes:
        if node.op == "Equal" and node.inputs[0] in graph.producer:
            u = graph.producer[node.inputs[0]]
            if u.op == "Unsqueeze" and u.inputs[0] in graph.producer and graph.producer[u.inputs[0]].op == "TopK":
                return u.inputs[0]
    return None


def _all_zero(graph: Graph, name: str) -> bool:
    return bool(np.all(graph.constants[name] == 0))


def root(tensors: Dict[str, Tensor], name: str) -> str:
    """The activation whose codes a view shares."""
    seen = 0
    while tensors[name].kind == "view":
        name = tensors[name].source
        seen += 1
        if seen > len(tensors):
            raise ValueError(f"view cycle at {name}")
    return name


# ----------------------------------------------------------------------------- arithmetic
def scale_of(absmax: float, dtype: str) -> float:
    """Symmetric scale; a tensor that is all zeros gets scale 1 (its codes are all 0)."""
    return float(absmax) / QMAX[dtype] if absmax > 0 else 1.0


def fake_quant(x: np.ndarray, scale, dtype: str) -> np.ndarray:
    """round-to-nearest(x / scale) saturated to [-Q, Q], times scale (float32)."""
    q = QMAX[dtype]
    s = np.asarray(scale, np.float64)
    return (np.clip(np.rint(x / s), -q, q) * s).astype(F32)


def weight_scales(w: np.ndarray, axis: int) -> np.ndarray:
    """Per output channel: max |w| over the other axes / 127, rounded to float32 (the scale
    i2x-codegen computes and divides by)."""
    other = tuple(a for a in range(w.ndim) if a != axis % w.ndim)
    absmax = np.abs(w).max(axis=other).astype(np.float64)
    return np.where(absmax > 0, absmax / QMAX["int8"], 1.0).astype(F32).astype(np.float64)


def per_channel(scales, ndim: int, axis: int) -> np.ndarray:
    """Per-channel scales shaped to broadcast along `axis` of an ndim-dimensional weight."""
    shape = [1] * ndim
    shape[axis % ndim] = -1
    return np.asarray(scales).reshape(shape)


def dequantize(codes: np.ndarray, scales: np.ndarray, axis: int) -> np.ndarray:
    """int8 codes times their per-channel scales (in float64, rounded once to float32)."""
    return (codes.astype(np.float64) * per_channel(scales, codes.ndim, axis)).astype(F32)


def quantize_weight(w: np.ndarray, axis: int, codes: Optional[np.ndarray] = None):
    """(fake-quantized weight, per-channel scales): round-to-nearest, or the given int8 codes
    (quant.gptq) at the same scales."""
    s = weight_scales(w, axis)
    if codes is None:
        return fake_quant(w, per_channel(s, w.ndim, axis), "int8"), s
    if codes.shape != w.shape or np.abs(codes.astype(np.int32)).max(initial=0) > QMAX["int8"]:
        raise ValueError(f"weight codes of shape {codes.shape} for a weight of shape {w.shape}")
    return dequantize(codes, s, axis), s


def roles(graph: Graph, tensors: Dict[str, Tensor]) -> Dict[str, List[str]]:
    """Per activation, which of the roles usually kept 16-bit it plays (issue 19's list): the
    input of a Softmax, of a LayerNormalization (its statistics), a residual sum, a position in
    metres, the light-time encoding."""
    out: Dict[str, List[str]] = {n: [] for n, t in tensors.items() if t.kind == "activation"}

    def add(name, role):
        r = root(tensors, name) if name in tensors else name
        if r in out and role not in out[r]:
            out[r].append(role)

    downstream = set()
    for node in graph.nodes:
        if node.op == "Softmax":
            add(node.inputs[0], "softmax input")
        elif node.op == "LayerNormalization":
            add(node.inputs[0], "LayerNorm input")
        elif node.op == "Add" and all(i in tensors and tensors[i].kind in ("activation", "view") for i in node.inputs):
            ln = [i for i in node.inputs if graph.producer.get(root(tensors, i)) is not None
                  and graph.producer[root(tensors, i)].op == "LayerNormalization"]
            if ln:
                add(node.outputs[0], "residual sum")
        # positions: the decoder's output in metres and everything computed from it or the pose
        if node.op == "Mul" and node.inputs[1] in graph.constants and node.inputs[0].startswith("/net/Reshape_output"):
            downstream.add(node.outputs[0])
        elif any(i in downstream or i == "agent_pose" for i in node.inputs):
            downstream.update(node.outputs)
    for name in downstream:
        if name in out:
            add(name, "position")
    for name in ("light_time",):
        for node in graph.consumers.get(name, []):
            add(node.outputs[0], "light-time encoding")
            for nxt in graph.consumers.get(node.outputs[0], []):
                add(nxt.outputs[0], "light-time encoding")
        add(name, "light-time encoding")
    return out
