"""The generated C++ models (float and fixed point) from Python, for `evaluate --cpp`.

The runner (tests/eval/i2xtraj_eval_runner.cc, CMake target i2xtraj_eval_runner) holds every
generated size of both numeric paths (i2xtraj_rt / i2xtraj_rt_n<N>, i2xtraj_rt_fixed /
i2xtraj_rt_fixed_n<N>) and answers requests over a pipe: the card's graph inputs of one window,
raw, in, init() + run(), the card's outputs out. A window runs at the smallest generated size
that holds its agents, its rows padded with zeros as the runtime's scene builder leaves them
(quant/frames.py does the same), and the outputs are trimmed back to its rows.
"""
from __future__ import annotations

import json
import os
import struct
import subprocess
from collections import Counter
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from . import preprocess as pp

REPO = Path(__file__).resolve().parents[2]
DEFAULT_RUNNER = REPO / "build" / "host-release" / "tests" / "eval" / "i2xtraj_eval_runner"
BUILD_HINT = ("build it with: cmake --preset host-release && cmake --build --preset host-release -j2 "
              "--target i2xtraj_eval_runner (or pass --cpp-runner PATH / set I2X_EVAL_RUNNER)")
OUTPUT_NAMES = ["traj_map", "traj_local", "agent_probs", "scene_probs", "mode_order"]
# Tensors whose first axis is the agent rows (N_max): padded in, trimmed out.
ROW_TENSORS = set(pp.GRAPH_INPUTS_FRAME) - {"light_time", "light_mask"} | {"traj_map", "traj_local", "agent_probs"}
NUMERIC = {"float": 0, "fixed": 1}
DTYPES = {"float32": np.float32, "int64": np.int64}


def find_runner(path: str | os.PathLike | None = None) -> Path:
    """The runner: `path`, else $I2X_EVAL_RUNNER, else the host-release build's; ValueError naming
    how to build it when there is none."""
    candidate = Path(path or os.environ.get("I2X_EVAL_RUNNER") or DEFAULT_RUNNER)
    if not candidate.is_file() or not os.access(candidate, os.X_OK):
        raise ValueError(f"the generated-model runner {candidate} is missing; {BUILD_HINT}")
    return candidate


class CppModels:
    """One runner process; `run(numeric, inputs)` runs one window on the generated model."""

    def __init__(self, runner: str | os.PathLike | None = None):
        self.path = find_runner(runner)
        described = subprocess.run([str(self.path), "--describe"], capture_output=True, text=True, timeout=60)
        if described.returncode != 0:
            raise ValueError(f"{self.path} --describe failed: {described.stderr.strip()}")
        self.layout = {numeric: {int(n): specs for n, specs in sizes.items()}
                       for numeric, sizes in json.loads(described.stdout).items()}
        want = pp.GRAPH_INPUTS + OUTPUT_NAMES
        for numeric, sizes in self.layout.items():
            for n, specs in sizes.items():
                names = [s["name"] for s in specs]
                if names != want:
                    raise ValueError(f"{self.path}: {numeric} N = {n} has tensors {names}, the card {want}")
        self.sizes = sorted(self.layout["float"])
        if sorted(self.layout["fixed"]) != self.sizes:
            raise ValueError(f"{self.path}: float sizes {self.sizes}, fixed {sorted(self.layout['fixed'])}")
        self.proc = subprocess.Popen([str(self.path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.counters: Dict[str, Counter] = {k: Counter() for k in NUMERIC}

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait(timeout=30)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def size_for(self, rows: int) -> int:
        for n in self.sizes:
            if rows <= n:
                return n
        raise ValueError(f"{rows} agent rows: more than the largest generated size {self.sizes[-1]}")

    def padded(self, inputs: Dict[str, np.ndarray]) -> tuple[Dict[str, np.ndarray], int, int]:
        """The card's inputs at the size that holds the window's rows: (inputs, rows, size)."""
        rows = int(inputs["agent_feat"].shape[0])
        size = self.size_for(rows)
        out = {}
        for spec in self.layout["float"][size][:len(pp.GRAPH_INPUTS)]:
            name = spec["name"]
            v = np.ascontiguousarray(inputs[name], dtype=DTYPES[spec["dtype"]])
            if name in ROW_TENSORS and v.shape[0] != size:
                full = np.zeros((size,) + v.shape[1:], v.dtype)
                full[:rows] = v
                v = full
            if v.size != spec["elements"]:
                raise ValueError(f"input {name}: {v.size} elements, N = {size} takes {spec['elements']}")
            out[name] = v
        return out, rows, size

    def run(self, numeric: str, inputs: Dict[str, np.ndarray], trim: bool = True) -> Dict[str, np.ndarray]:
        """Outputs of the generated `numeric` ("float" or "fixed") model on one window's inputs
        (any row count up to the largest size), trimmed to the window's rows unless trim=False;
        with "saturated_inputs" and "index_errors" of this run."""
        full, rows, size = self.padded(inputs)
        specs = self.layout[numeric][size]
        payload = b"".join(full[s["name"]].tobytes() for s in specs[:len(pp.GRAPH_INPUTS)])
        self.proc.stdin.write(b"I2XR" + struct.pack("=IIQ", NUMERIC[numeric], size, len(payload)) + payload)
        self.proc.stdin.flush()
        status = self._read(4)
        if struct.unpack("=I", status)[0] != 0:
            (length,) = struct.unpack("=I", self._read(4))
            raise ValueError(f"{self.path}: {self._read(length).decode()}")
        saturated, index_errors = struct.unpack("=qq", self._read(16))
        out: Dict[str, np.ndarray] = {}
        shapes = self._output_shapes(size)
        for s in specs[len(pp.GRAPH_INPUTS):]:
            dtype = np.dtype(DTYPES[s["dtype"]])
            v = np.frombuffer(self._read(s["elements"] * dtype.itemsize), dtype).reshape(shapes[s["name"]])
            out[s["name"]] = v[:rows] if trim and s["name"] in ROW_TENSORS else v
        c = self.counters[numeric]
        c["windows"] += 1
        c[f"N={size}"] += 1
        c["saturated_inputs"] += saturated
        c["index_errors"] += index_errors
        out["saturated_inputs"], out["index_errors"] = np.int64(saturated), np.int64(index_errors)
        return out

    def _output_shapes(self, size: int) -> Dict[str, tuple]:
        k = self.layout["float"][size][-1]["elements"]  # mode_order: [K]
        elems = {s["name"]: s["elements"] for s in self.layout["float"][size]}
        t_f = elems["traj_map"] // (size * k * 2)
        return {"traj_map": (size, k, t_f, 2), "traj_local": (size, k, t_f, 2), "agent_probs": (size, k),
                "scene_probs": (k,), "mode_order": (k,)}

    def _read(self, count: int) -> bytes:
        data = self.proc.stdout.read(count)
        if len(data) != count:
            raise ValueError(f"{self.path} ended (exit {self.proc.poll()}) in the middle of a reply")
        return data


def predictor(models: CppModels, numeric: str):
    """An evaluate.Predictor over the generated model: map-frame paths [N, K, T_f, 2] and the
    agents' mode probabilities [N, K], both in the model's sorted scene-mode order (one order for
    every agent, so joint scene k is column k, as for PyTorch)."""
    from . import data

    def predict(sample, frame):
        out = models.run(numeric, data.graph_inputs(frame, sample.map_t.inputs))
        return np.array(out["traj_map"]), np.array(out["agent_probs"])
    return predict


def torch_parity(models: CppModels, net, samples: List, count: int = 4,
                 pick: Optional[List[int]] = None) -> Dict[str, float]:
    """Sanity before scoring: the generated float model vs PyTorch (the exporter's wrapper, the
    ONNX graph's own outputs) on the same padded inputs of `count` windows spread over the list
    (or the indices `pick`): the worst absolute difference per output, the worst excess over the
    exporter's parity bound (export.parity_excess, <= 0 passes) and the fixed model's worst
    position difference from the float one (any mode, step and agent)."""
    from . import data
    from .export import parity_excess, torch_outputs

    idx = pick if pick is not None else _spread_over_sizes(models, samples, count)
    worst = {"traj_map": 0.0, "agent_probs": 0.0, "scene_probs": 0.0, "mode_order_mismatch": 0,
             "fixed_traj_map_vs_float": 0.0, "windows": len(idx), "sizes": [], "excess_over_bound": -np.inf,
             "bound": "1e-5 + 1e-6 max|torch| per tensor"}
    for i in idx:
        smp = samples[i]
        inputs = data.graph_inputs(smp.frame, smp.map_t.inputs)
        full, rows, size = models.padded(inputs)
        ref = torch_outputs(net, full)
        got = models.run("float", inputs)
        fixed = models.run("fixed", inputs)
        worst["sizes"].append(size)
        for name in ("traj_map", "agent_probs", "scene_probs"):
            want = ref[name][:rows] if name in ROW_TENSORS else ref[name]
            worst[name] = max(worst[name], float(np.abs(got[name] - want).max()))
            worst["excess_over_bound"] = max(worst["excess_over_bound"], parity_excess(got[name], want))
        worst["mode_order_mismatch"] += int(not np.array_equal(got["mode_order"], ref["mode_order"]))
        worst["fixed_traj_map_vs_float"] = max(worst["fixed_traj_map_vs_float"],
                                               float(np.abs(_interval_order(fixed) - _interval_order(got)).max()))
    return worst


def _spread_over_sizes(models: CppModels, samples: List, count: int) -> List[int]:
    """`count` window indices: the first window of each generated size present (every size's code
    is checked), then windows spread over the list."""
    by_size: Dict[int, int] = {}
    for i, smp in enumerate(samples):
        by_size.setdefault(models.size_for(int(smp.frame["agent_feat"].shape[0])), i)
    idx = sorted(by_size.values())[:count]
    for i in np.linspace(0, len(samples) - 1, count):
        if len(idx) >= min(count, len(samples)):
            break
        if int(i) not in idx:
            idx.append(int(i))
    return sorted(idx)


def _interval_order(out: Dict[str, np.ndarray]) -> np.ndarray:
    """traj_map with its columns put back in maneuver-interval order (undoing the Gather by
    mode_order), so two nearly equal scene probabilities in the other order are not metres."""
    inv = np.argsort(out["mode_order"])
    return out["traj_map"][:, inv]
