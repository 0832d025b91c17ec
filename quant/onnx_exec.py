"""A small numpy executor of the exported ONNX graph (opset 17, the ops of model/i2xtraj/onnx_ops.py).

Debian's python3-onnx 1.12 has no onnx.reference, and calibration needs a hook on every tensor
(range collection, fake quantization), so the graph runs here node by node in float32.

The graph is exported at N_max rows; `Graph.run(..., rows=n)` runs it at n rows the way
`i2x-codegen --dim N_max=n` re-sizes it: every Reshape target starting with N_max and every
constant that is one value repeated along a leading N_max axis follow n. The runtime runs the
smallest generated size that holds the agents present, so calibration sees the same padding rows.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional

import numpy as np
import onnx
from onnx import numpy_helper

F32 = np.float32
Hook = Callable[[str, np.ndarray], np.ndarray]


@dataclass
class Node:
    op: str
    name: str
    inputs: List[str]
    outputs: List[str]
    attrs: Dict[str, object]


@dataclass
class Graph:
    nodes: List[Node]
    constants: Dict[str, np.ndarray]
    inputs: List[str]
    outputs: List[str]
    n_max: int
    float_inputs: List[str] = field(default_factory=list)  # graph inputs of dtype float32
    producer: Dict[str, Node] = field(default_factory=dict)
    consumers: Dict[str, List[Node]] = field(default_factory=dict)

    def __post_init__(self):
        for node in self.nodes:
            for o in node.outputs:
                self.producer[o] = node
            for i in node.inputs:
                if i:
                    self.consumers.setdefault(i, []).append(node)

    def downstream(self, name: str) -> set:
        """Every tensor computed from `name`, itself included."""
        out, todo = {name}, [name]
        while todo:
            for node in self.consumers.get(todo.pop(), []):
                for o in node.outputs:
                    if o not in out:
                        out.add(o)
                        todo.append(o)
        return out

    def resized_constant(self, name: str, rows: int) -> np.ndarray:
        """A constant at `rows` rows where it is one value repeated along a leading N_max axis."""
        c = self.constants[name]
        if rows == self.n_max or c.ndim == 0 or c.shape[0] != self.n_max:
            return c
        if not np.all(c == c[:1]):
            raise ValueError(f"constant {name} has N_max={self.n_max} rows that differ: cannot re-size")
        return c[:rows]

    def run(self, feeds: Dict[str, np.ndarray], rows: Optional[int] = None, hook: Optional[Hook] = None,
            keep: bool = False, start: Optional[Dict[str, np.ndarray]] = None) -> Dict[str, np.ndarray]:
        """Outputs (every tensor with keep). hook(name, value) sees each float tensor, graph inputs
        included, and may return a replacement (fake quantization). `start` holds tensors already
        computed (e.g. the static stage of this intersection): their producers are skipped."""
        rows = self.n_max if rows is None else rows
        env: Dict[str, np.ndarray] = {}
        for name in self.inputs:
            v = feeds[name]
            env[name] = hook(name, v) if hook is not None and v.dtype == F32 else v
        if start:
            env.update(start)
        for node in self.nodes:
            if node.outputs[0] in env:
                continue
            args = [self._value(i, env, rows) for i in node.inputs]
            outs = OPS[node.op](node, args, rows, self.n_max)
            for name, v in zip(node.outputs, outs):
                if hook is not None and v.dtype == F32:
                    v = hook(name, v)
                env[name] = v
        return env if keep else {o: env[o] for o in self.outputs}

    def _value(self, name: str, env: Dict[str, np.ndarray], rows: int):
        if not name:
            return None
        if name in env:
            return env[name]
        return self.resized_constant(name, rows)


def load(path: Path, n_max: int) -> Graph:
    model = onnx.load(str(path))
    g = model.graph
    constants = {i.name: numpy_helper.to_array(i) for i in g.initializer}
    nodes = []
    for n in g.node:
        attrs = {a.name: onnx.helper.get_attribute_value(a) for a in n.attribute}
        if n.op_type == "Constant":
            constants[n.output[0]] = numpy_helper.to_array(attrs["value"])
            continue
        if n.op_type not in OPS:
            raise ValueError(f"node {n.name}: operator {n.op_type} is not supported by quant/onnx_exec.py")
        nodes.append(Node(n.op_type, n.name, list(n.input), list(n.output), attrs))
    # Identity of a constant is a constant (the exporter shares weights that way).
    for node in list(nodes):
        if node.op == "Identity" and node.inputs[0] in constants:
            constants[node.outputs[0]] = constants[node.inputs[0]]
            nodes.remove(node)
    init_names = {i.name for i in g.initializer}
    inputs = [v.name for v in g.input if v.name not in init_names]
    floats = [v.name for v in g.input if v.name in inputs and v.type.tensor_type.elem_type == onnx.TensorProto.FLOAT]
    return Graph(nodes, constants, inputs, [v.name for v in g.output], n_max, floats)


# ----------------------------------------------------------------------------- operators
def _axes(args, attrs, index=1):
    if len(args) > index and args[index] is not None:
        return tuple(int(a) for a in args[index])
    return tuple(attrs.get("axes", ())) or None


def _reduce(fn):
    def op(node, args, rows, n_max):
        axes = _axes(args, node.attrs)
        keep = bool(node.attrs.get("keepdims", 1))
        return [fn(args[0], axis=axes, keepdims=keep).astype(args[0].dtype)]
    return op


def _layernorm(node, args, rows, n_max):
    x, w, b = args[0], args[1], args[2] if len(args) > 2 else None
    axis = node.attrs.get("axis", -1)
    eps = F32(node.attrs.get("epsilon", 1e-5))
    mean = x.mean(axis=axis, keepdims=True, dtype=F32)
    d = x - mean
    var = (d * d).mean(axis=axis, keepdims=True, dtype=F32)
    y = d / np.sqrt(var + eps) * w
    return [(y + b if b is not None else y).astype(F32)]


def _softmax(node, args, rows, n_max):
    x = args[0]
    axis = node.attrs.get("axis", -1)
    e = np.exp(x - x.max(axis=axis, keepdims=True))
    return [(e / e.sum(axis=axis, keepdims=True)).astype(F32)]


def _reshape(node, args, rows, n_max):
    shape = [int(s) for s in args[1]]
    if shape and shape[0] == n_max:
        shape[0] = rows
    x = args[0]
    shape = [x.shape[i] if s == 0 else s for i, s in enumerate(shape)]
    return [x.reshape(shape)]


def _slice(node, args, rows, n_max):
    x = args[0]
    starts, ends = args[1], args[2]
    axes = args[3] if len(args) > 3 and args[3] is not None else range(len(starts))
    steps = args[4] if len(args) > 4 and args[4] is not None else [1] * len(starts)
    index = [slice(None)] * x.ndim
    for s, e, a, st in zip(starts, ends, axes, steps):
        index[int(a)] = slice(int(s), int(min(e, np.iinfo(np.int64).max)), int(st))
    return [x[tuple(index)]]


def _gather(node, args, rows, n_max):
    axis = node.attrs.get("axis", 0)
    data, idx = args
    idx = np.where(idx < 0, idx + data.shape[axis], idx)
    return [np.take(data, idx, axis=axis)]


def _gemm(node, args, rows, n_max):
    a, b = args[0], args[1]
    if node.attrs.get("transA", 0):
        a = a.T
    if node.attrs.get("transB", 0):
        b = b.T
    y = F32(node.attrs.get("alpha", 1.0)) * (a @ b)
    if len(args) > 2 and args[2] is not None:
        y = y + F32(node.attrs.get("beta", 1.0)) * args[2]
    return [y.astype(F32)]


def _topk(node, args, rows, n_max):
    x, k = args[0], int(args[1][0])
    axis = node.attrs.get("axis", -1)
    order = np.argsort(-x if node.attrs.get("largest", 1) else x, axis=axis, kind="stable")
    idx = np.take(order, np.arange(k), axis=axis)
    return [np.take_along_axis(x, idx, axis=axis), idx.astype(np.int64)]


def _clip(node, args, rows, n_max):
    lo = args[1] if len(args) > 1 and args[1] is not None else None
    hi = args[2] if len(args) > 2 and args[2] is not None else None
    return [np.clip(args[0], lo, hi).astype(args[0].dtype)]


def _leaky(node, args, rows, n_max):
    x = args[0]
    alpha = F32(node.attrs.get("alpha", 0.01))
    return [np.where(x >= 0, x, x * alpha).astype(F32)]


def _unsqueeze(node, args, rows, n_max):
    x = args[0]
    for a in sorted(int(a) for a in args[1]):
        x = np.expand_dims(x, a if a >= 0 else a + x.ndim + 1)
    return [x]


def _squeeze(node, args, rows, n_max):
    axes = _axes(args, node.attrs)
    return [np.squeeze(args[0], axis=axes)]


def _cast(node, args, rows, n_max):
    return [args[0].astype(onnx.mapping.TENSOR_TYPE_TO_NP_TYPE[node.attrs["to"]])]


def _binary(fn):
    return lambda node, args, rows, n_max: [fn(args[0], args[1]).astype(np.result_type(args[0], args[1]))]


OPS: Dict[str, Callable] = {
    "Add": _binary(np.add), "Sub": _binary(np.subtract), "Mul": _binary(np.multiply),
    "Div": _binary(np.divide), "MatMul": _binary(np.matmul),
    "Relu": lambda node, args, r, n: [np.maximum(args[0], F32(0))],
    "LeakyRelu": _leaky, "Sin": lambda node, args, r, n: [np.sin(args[0]).astype(F32)],
    "LayerNormalization": _layernorm, "Softmax": _softmax, "Reshape": _reshape, "Slice": _slice,
    "Gather": _gather, "Gemm": _gemm, "TopK": _topk, "Clip": _clip, "Unsqueeze": _unsqueeze,
    "Squeeze": _squeeze, "Identity": lambda node, args, r, n: [args[0]],
    "Transpose": lambda node, args, r, n: [np.transpose(args[0], node.attrs.get("perm"))],
    "Concat": lambda node, args, r, n: [np.concatenate(args, axis=node.attrs["axis"])],
    "ReduceSum": _reduce(np.sum), "ReduceMax": _reduce(np.max),
    # The per-agent mode sort (issue 16): TopK's indices == arange, cast to a 0/1 permutation.
    "Equal": lambda node, args, r, n: [np.equal(args[0], args[1])], "Cast": _cast,
}
