"""A QDQ ONNX file of the committed quantization, for ONNX Runtime's int8 kernels (issue 15 item 3).

    /usr/bin/python3 -m quant.qdq_export --onnx models/i2xtraj-rt/i2xtraj_rt.onnx --out OUT.onnx \
        [--params models/i2xtraj-rt/quant_params.json] [--int16 float|qdq16]

Every MatMul and Gemm of the graph gets its inputs through QuantizeLinear/DequantizeLinear with the
scales of quant_params.json (quant/README.md): activations per tensor, symmetric (zero point 0),
at their calibrated dtype; weights stored int8 per output channel (MatMul B [K, N]: axis 1; Gemm B
with transB: axis 0) behind a DequantizeLinear with those per-channel scales; Gemm biases int32 at
input scale x weight scale. Codes as the fixed-point model's: nearbyint (ties to even), clipped to
+-127 (+-32767 for int16; -128 / -32768 unused). ORT's QDQ transformer fuses DQ -> MatMul into its
integer kernels where both sides are int8.

A GEMM whose activation input is int16 (most of this model's: residual sums, positions, LayerNorm
outputs) has no int8 x int8 kernel in ONNX Runtime. Three forms (`--int16`):
- `float` (the default): the activation stays float, the weight is stored as its int8 codes
  times the scales, in float (the same numbers as a DQ; ORT runs a float GEMM);
- `weight-dq`: the activation stays float, the weight is int8 behind a DequantizeLinear (ORT
  fuses it into MatMulNBits, its weight-only 8-bit kernel);
- `qdq16`: int16 Q/DQ (com.microsoft domain; the model keeps opset 17) around the activation too,
  the fixed model's numbers, which ORT runs as a DQ then the weight-only kernel.
The summary says how many GEMMs are int8 x int8 (ORT's QGemm / MatMulIntegerToFloat).

Any size i2x-codegen re-sized (`--dim N_max=N`, build/.../models/i2xtraj_rt_n<N>.onnx) takes the same
parameters: the file is checked against the committed ONNX file (its SHA-256, quant.params.load)
and every GEMM input of the given graph must have an entry.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Dict, List

import numpy as np
import onnx
from onnx import helper, numpy_helper

from . import params as qparams

REPO = Path(__file__).resolve().parents[1]
DEFAULT_PARAMS = REPO / "models" / "i2xtraj-rt" / qparams.PARAMS_FILE
LIMITS = {"int8": (127, np.int8, onnx.TensorProto.INT8), "int16": (32767, np.int16, onnx.TensorProto.INT16),
          "int32": (2**31 - 1, np.int32, onnx.TensorProto.INT32)}
MS_DOMAIN = "com.microsoft"


def quantize(values: np.ndarray, scales: np.ndarray, axis: int | None, dtype: str) -> np.ndarray:
    """codes = clip(nearbyint(values / scale), -limit, limit): per channel along `axis`, or per tensor."""
    limit, np_type, _ = LIMITS[dtype]
    s = np.asarray(scales, np.float64)
    if axis is not None:
        shape = [1] * values.ndim
        shape[axis] = -1
        s = s.reshape(shape)
    return np.clip(np.rint(values.astype(np.float64) / s), -limit, limit).astype(np_type)


class Exporter:
    def __init__(self, model: onnx.ModelProto, tensors: Dict[str, dict], int16: str):
        self.model, self.tensors, self.int16 = model, tensors, int16
        g = model.graph
        self.inits = {i.name: i for i in g.initializer}
        self.producer = {o: n for n in g.node for o in n.output}
        self.new_inits: List[onnx.TensorProto] = []
        self.done: Dict[str, str] = {}  # tensor -> its dequantized name
        self.counts = {"gemms": 0, "int8_x_int8": 0, "int16_activation": 0, "activation_qdq": 0,
                       "weights_per_channel": 0, "biases_int32": 0, "selections": 0}
        self.uses_ms = False

    def constant(self, name: str) -> np.ndarray | None:
        """An initializer's value, through Identity nodes (shared weights)."""
        while name not in self.inits:
            n = self.producer.get(name)
            if n is None or n.op_type != "Identity":
                return None
            name = n.input[0]
        return numpy_helper.to_array(self.inits[name])

    def entry(self, name: str) -> dict:
        e = self.tensors.get(name)
        if e is None:
            raise ValueError(f"tensor {name} (a GEMM input) has no entry in the parameter file")
        return e

    def _init(self, name: str, value: np.ndarray) -> str:
        self.new_inits.append(numpy_helper.from_array(value, name))
        return name

    def activation(self, name: str, nodes: List[onnx.NodeProto]) -> str | None:
        """The Q/DQ'd name of an activation input, or None where it stays float."""
        e = self.entry(name)
        dtype = e.get("dtype")
        if dtype not in ("int8", "int16"):
            raise ValueError(f"tensor {name}: a GEMM activation of kind {e['kind']} dtype {dtype}")
        if dtype == "int16" and self.int16 != "qdq16":
            return None
        if name in self.done:
            return self.done[name]
        _, np_type, _ = LIMITS[dtype]
        scale = self._init(f"{name}__qdq_scale", np.array(e["scale"], np.float32))
        zero = self._init(f"{name}__qdq_zero", np.array(0, np_type))
        domain = MS_DOMAIN if dtype == "int16" else ""
        self.uses_ms |= bool(domain)
        q, dq = f"{name}__q", f"{name}__dq"
        nodes.append(helper.make_node("QuantizeLinear", [name, scale, zero], [q], name=f"{name}__Q", domain=domain))
        nodes.append(helper.make_node("DequantizeLinear", [q, scale, zero], [dq], name=f"{name}__DQ", domain=domain))
        self.done[name] = dq
        self.counts["activation_qdq"] += 1
        return dq

    def channels(self, name: str, dtype: str, scales, axis: int | None, nodes: List[onnx.NodeProto]) -> str:
        """A constant stored quantized (per channel along axis) behind a DequantizeLinear."""
        if name in self.done:
            return self.done[name]
        value = self.constant(name)
        if value is None:
            raise ValueError(f"tensor {name}: a {dtype} weight/bias that is not a constant")
        codes = quantize(value, scales, axis, dtype)
        q = self._init(f"{name}__{dtype}", codes)
        scale = self._init(f"{name}__scale", np.asarray(scales, np.float32))
        zero = self._init(f"{name}__zero", np.zeros(len(scales), LIMITS[dtype][1]))
        attrs = {"axis": axis} if axis is not None else {}
        nodes.append(helper.make_node("DequantizeLinear", [q, scale, zero], [f"{name}__dq"], name=f"{name}__DQ",
                                      **attrs))
        self.done[name] = f"{name}__dq"
        return self.done[name]

    def fake_quantized(self, name: str, scales, axis: int) -> str:
        """A weight as float(int8 codes) x scale per channel: a DQ done at export time."""
        key = f"{name}__fq"
        if key not in self.done:
            value = self.constant(name)
            if value is None:
                raise ValueError(f"tensor {name}: an int8 weight that is not a constant")
            shape = [1] * value.ndim
            shape[axis] = -1
            s = np.asarray(scales, np.float32).reshape(shape)
            self._init(key, (quantize(value, scales, axis, "int8").astype(np.float32) * s).astype(np.float32))
            self.done[key] = key
        return self.done[key]

    def gemm(self, n: onnx.NodeProto, nodes: List[onnx.NodeProto]) -> None:
        self.counts["gemms"] += 1
        a, b = n.input[0], n.input[1]
        ea, eb = self.entry(a), self.entry(b)
        if ea["kind"] == "mask":  # the per-agent mode sort's one-hot product: an exact row pick, float
            self.counts["selections"] += 1
            return
        if ea["kind"] == "weight":  # a constant on the left (the smooth decoder's basis): int8 per row
            qb = self.activation(b, nodes)
            if qb is None and self.int16 == "float":
                n.input[0] = self.fake_quantized(a, ea["scales"], ea["axis"])
            else:
                n.input[0] = self.channels(a, "int8", ea["scales"], ea["axis"], nodes)
            self.counts["weights_per_channel"] += 1
            self.counts["int16_activation"] += eb.get("dtype") == "int16"
            n.input[1] = qb or b
            return
        qa = self.activation(a, nodes)
        if eb["kind"] == "weight" and qa is None and self.int16 == "float":
            qb = self.fake_quantized(b, eb["scales"], eb["axis"])
            self.counts["weights_per_channel"] += 1
            b_int8 = True
        elif eb["kind"] == "weight":
            qb = self.channels(b, "int8", eb["scales"], eb["axis"], nodes)
            self.counts["weights_per_channel"] += 1
            b_int8 = True
        else:
            qb = self.activation(b, nodes)
            b_int8 = eb.get("dtype") == "int8"
        if ea.get("dtype") == "int8" and b_int8:
            self.counts["int8_x_int8"] += 1
        if ea.get("dtype") == "int16":
            self.counts["int16_activation"] += 1
        n.input[0] = qa or a
        n.input[1] = qb or b
        if n.op_type == "Gemm" and len(n.input) > 2 and n.input[2] and qa is not None:
            ec = self.entry(n.input[2])
            if ec["kind"] == "bias":  # int32 at input scale x weight scale: only beside a quantized input
                n.input[2] = self.channels(n.input[2], "int32", ec["scales"], 0, nodes)
                self.counts["biases_int32"] += 1

    def run(self) -> onnx.ModelProto:
        out: List[onnx.NodeProto] = []
        for n in self.model.graph.node:
            if n.op_type in ("MatMul", "Gemm"):
                self.gemm(n, out)
            out.append(n)
        g = self.model.graph
        del g.node[:]
        g.node.extend(out)
        g.initializer.extend(self.new_inits)
        if self.uses_ms and not any(o.domain == MS_DOMAIN for o in self.model.opset_import):
            self.model.opset_import.append(helper.make_opsetid(MS_DOMAIN, 1))
        return self.model


def export(onnx_path: Path, params_path: Path, out: Path, int16: str = "float") -> dict:
    committed = params_path.parent / json.loads(params_path.read_text())["onnx_file"]
    tensors = qparams.load(params_path, committed)["tensors"]
    model = onnx.load(str(onnx_path))
    ex = Exporter(model, tensors, int16)
    qdq = ex.run()
    if not ex.uses_ms:
        onnx.checker.check_model(qdq, full_check=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(qdq, str(out))
    return {"onnx": str(onnx_path), "params": str(params_path), "out": str(out), "int16": int16, **ex.counts}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python3 -m quant.qdq_export", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--onnx", type=Path, required=True, help="the committed ONNX file or a re-sized one")
    p.add_argument("--params", type=Path, default=DEFAULT_PARAMS)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--int16", choices=("float", "weight-dq", "qdq16"), default="float",
                   help="GEMMs with an int16 activation: float activation and dequantized weights (default), "
                        "float activation and DQ'd int8 weights, or int16 Q/DQ (see above)")
    a = p.parse_args(argv)
    try:
        summary = export(a.onnx, a.params, a.out, a.int16)
    except (ValueError, qparams.ParamsError) as err:
        print(f"qdq_export: {err}", file=sys.stderr)
        return 1
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
