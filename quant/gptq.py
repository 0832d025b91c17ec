"""Error-compensating rounding of the int8 weights (GPTQ, Frantar et al. 2023, section 3).

Round-to-nearest makes each weight's error independent of the inputs it meets. For a MatMul
y = x W with W [K, N] and per-column scales s_j, the output error of column j is x (W_j - Q_j):
its expected square is e_j^T H e_j with H = E[x^T x] over the calibration frames. GPTQ rounds the
rows of W one at a time and spreads each row's rounding error over the rows not yet rounded, in
the proportions H's inverse gives, so that e^T H e stays near its minimum. The scales stay
max |W_j| / 127 (the codes the generator would compute), only the codes change: the parameter
file carries them (quant/README.md "Weight codes") and i2x-codegen takes them as they are.

On the issue-16 model the int8 weights alone (activations float) cost 0.051 m at the last step
on the selection frames with round-to-nearest and 0.030 m with these codes; on the held-out golden
scenes 0.062 m and 0.032 m (the budget is 0.06 m); the worst mode probability 0.072 and 0.029.
"""
from __future__ import annotations

from typing import Dict, Iterable, List, Tuple

import numpy as np

from . import scheme
from .frames import Frame
from .onnx_exec import Graph

DAMPING = 0.01  # of H's mean diagonal, added to the diagonal: H is singular where inputs are correlated


def coded_weights(graph: Graph, tensors: Dict[str, scheme.Tensor]) -> Dict[str, Tuple[List[str], bool]]:
    """The weights that get codes: a MatMul's or Gemm's right operand (the generator reads them
    by their ONNX name; the smooth decoder's constant left operand is renamed when the generator
    swaps the operands, so it keeps nearest rounding). Per weight: the inputs it multiplies (their
    sum, see factored_pairs) and whether it is stored [N, K] (Gemm transB)."""
    out = {}
    for node in graph.nodes:
        if node.op not in ("MatMul", "Gemm") or len(node.inputs) < 2:
            continue
        w = node.inputs[1]
        t = tensors.get(w)
        if t is not None and t.kind == "weight" and graph.constants[w].ndim == 2 and w not in out:
            out[w] = ([node.inputs[0]], node.op == "Gemm" and t.axis == 0)
    for w1, w2, a, b in factored_pairs(graph, out):
        out[w1] = out[w2] = ([a, b], False)
    return out


def factored_pairs(graph: Graph, coded) -> List[Tuple[str, str, str, str]]:
    """A W1 (+ c) + B W2 with W1 and W2 equal (the exporter's copies of one projection): i2x-codegen
    computes (A + B) W once (passes.cc, factor_shared_matmul) when both have the same codes,
    so both get the codes of W for the input A + B. (w1, w2, a, b) per such sum."""
    producer = {o: n for n in graph.nodes for o in n.outputs}

    def linear(t):  # (input, weight) of t = x W or t = c + x W, else None
        n = producer.get(t)
        if n is not None and n.op == "Add":
            rest = [i for i in n.inputs if not (i in graph.constants and graph.constants[i].ndim == 1)]
            n = producer.get(rest[0]) if len(rest) == 1 and len(n.inputs) == 2 else None
        if n is None or n.op != "MatMul" or n.inputs[1] not in coded:
            return None
        return n.inputs[0], n.inputs[1]

    pairs = []
    for node in graph.nodes:
        if node.op != "Add" or len(node.inputs) != 2:
            continue
        x, y = linear(node.inputs[0]), linear(node.inputs[1])
        if x is None or y is None or x[1] == y[1]:
            continue
        w1, w2 = graph.constants[x[1]], graph.constants[y[1]]
        if w1.shape == w2.shape and np.array_equal(w1, w2):
            pairs.append((x[1], y[1], x[0], y[0]))
    return pairs


def input_moments(graph: Graph, weights: Dict[str, Tuple[List[str], bool]],
                  frames: Iterable[Frame]) -> Dict[str, np.ndarray]:
    """Per weight: sum over the frames' rows of x^T x for its input x, the sum of its inputs
    (float run; [K, K])."""
    h: Dict[str, np.ndarray] = {}
    for f in frames:
        out = graph.run(f.inputs, rows=f.size, keep=True)
        for w, (x_names, _) in weights.items():
            x = sum((out[n] if n in out else f.inputs[n]).astype(np.float64) for n in x_names)
            x = x.reshape(-1, x.shape[-1])
            h[w] = h[w] + x.T @ x if w in h else x.T @ x
    return h


def round_rows(w: np.ndarray, h: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """Int8 codes of w [K, N] at the per-column `scales`, row by row, each row's rounding error
    carried into the later rows through H's inverse (upper Cholesky factor). An input never seen
    (a zero row and column of H) is rounded to nearest and carries nothing."""
    k = w.shape[0]
    w = w.astype(np.float64).copy()
    h = h.astype(np.float64).copy()
    dead = np.diag(h) == 0
    h[dead, dead] = 1.0
    h += DAMPING * float(np.mean(np.diag(h))) * np.eye(k)
    u = np.linalg.cholesky(np.linalg.inv(h)).T
    codes = np.zeros(w.shape, np.int8)
    for r in range(k):
        q = np.clip(np.rint(w[r] / scales), -127, 127)
        codes[r] = q
        err = (w[r] - q * scales) / u[r, r]
        w[r + 1:] -= np.outer(u[r, r + 1:], err)
    return codes


def weight_codes(graph: Graph, tensors: Dict[str, scheme.Tensor], frames: Iterable[Frame]) -> Dict[str, np.ndarray]:
    """Per coded weight: its int8 codes in the constant's own layout (the ONNX tensor's shape)."""
    weights = coded_weights(graph, tensors)
    moments = input_moments(graph, weights, frames)
    out = {}
    for w, (_, transposed) in weights.items():
        c = graph.constants[w]
        kn = c.T if transposed else c
        scales = scheme.weight_scales(c, tensors[w].axis)
        codes = round_rows(kn, moments[w], scales)
        out[w] = codes.T.copy() if transposed else codes
    return out
