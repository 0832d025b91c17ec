"""quant_params.json: writing it, and reading it back with every check a consumer needs.

The format is documented in quant/README.md. `load()` is what a consumer (the generator's
Python-side checks, tests) calls: it refuses a file that does not match the ONNX file, is not
this format, or has a tensor without a dtype or with a scale that is not a positive finite number.
"""
from __future__ import annotations

import base64
import binascii
import hashlib
import json
import math
from pathlib import Path
from typing import Dict

import numpy as np

from . import scheme

PARAMS_FILE = "quant_params.json"
FORMAT = "i2x-quant-params/1"
SCALED_KINDS = {"activation", "view", "weight", "bias", "norm_weight", "norm_bias"}


class ParamsError(ValueError):
    """The parameter file cannot be used with this model."""


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _f(v) -> float:
    return float(np.float64(v))


def encode_codes(codes: np.ndarray) -> str:
    """Int8 weight codes, row-major in the ONNX tensor's layout, as base64 (RFC 4648, padded)."""
    return base64.b64encode(np.ascontiguousarray(codes, np.int8).tobytes()).decode("ascii")


def decode_codes(text, shape=None, name: str = "?") -> np.ndarray:
    """The codes of encode_codes, checked: base64, every code in [-127, 127], and `shape`'s size."""
    try:
        raw = base64.b64decode(text, validate=True) if isinstance(text, str) else None
    except (binascii.Error, ValueError):
        raw = None
    if raw is None:
        raise ParamsError(f"tensor {name}: weight codes are not base64 text")
    codes = np.frombuffer(raw, np.int8)
    if codes.size and int(codes.min()) < -127:
        raise ParamsError(f"tensor {name}: a weight code is -128 (codes are in [-127, 127])")
    if shape is not None:
        if codes.size != int(np.prod(shape)):
            raise ParamsError(f"tensor {name}: {codes.size} weight codes for a weight of shape {list(shape)}")
        codes = codes.reshape(shape)
    return codes.copy()


def _range_entry(choice: dict, stats, dtype: str, scale: float) -> dict:
    c = choice[dtype]
    return {"dtype": dtype, "scale": _f(scale), "range": _f(c["range"]), "range_method": c["method"],
            "observed": [_f(stats.lo), _f(stats.hi)] if stats is not None else None}


def build(card, sha: str, graph, tensors: Dict[str, scheme.Tensor], plan, choices, stats, weight_params,
          provenance, calibration: dict) -> dict:
    entries: Dict[str, dict] = {}
    role_of = scheme.roles(graph, tensors)
    for name, t in tensors.items():
        e = {"kind": t.kind, "op": t.op, "stage": t.stage}
        if t.kind == "activation":
            e.update(_range_entry(choices[name], stats.get(name), plan.dtype[name], plan.scale[name]))
            e["roles"] = role_of[name]
        elif t.kind == "view":
            r = scheme.root(tensors, name)
            e.update({"same_as": r, "dtype": plan.dtype[r], "scale": _f(plan.scale[r])})
        elif t.kind == "weight":
            e.update({"dtype": "int8", "axis": t.axis, "input": t.input,
                      "scales": [_f(s) for s in weight_params[name]["scales"]]})
            if "codes" in weight_params[name]:
                e.update({"rounding": "gptq", "codes": encode_codes(weight_params[name]["codes"])})
        elif t.kind == "bias":
            e.update({"dtype": "int32", "weight": t.weight, "input": t.input,
                      "scales": [_f(s) for s in weight_params[name]["scales"]]})
        elif t.kind in ("norm_weight", "norm_bias"):
            e.update({"dtype": "int16", "scale": _f(weight_params[name]["scale"])})
        elif t.kind == "accumulator":
            e.update({"dtype": "int32"})
        elif t.kind in ("mask", "constant", "boundary"):
            e.update({"dtype": "float"})
        entries[name] = e
    counts = {d: sum(1 for e in entries.values() if e["kind"] == "activation" and e["dtype"] == d)
              for d in ("int8", "int16")}
    return {
        "format": FORMAT,
        "model": card["name"], "model_version": card["version"], "onnx_file": card["onnx_file"],
        "onnx_sha256": sha,
        "conventions": "symmetric, zero point 0; real = scale * code; weights int8 per output channel (axis), "
                       "codes round-to-nearest(w / scale) unless the entry carries its codes (base64 int8 in the "
                       "ONNX tensor's row-major layout, rounding gptq), "
                       "biases int32 at scale input_scale * weight_scale[c]; activations int8 (|code| <= 127) or "
                       "int16 (|code| <= 32767) per tensor; views share the codes of `same_as`; accumulators are "
                       "int32 inside a fused kernel; masks, constants and boundary inputs stay float",
        "calibration": {**calibration, "source": card["calibration"]["file"], "static_inputs": provenance,
                        "activations": counts, "command": "/usr/bin/python3 -m quant.calibrate --model-dir "
                        "models/i2xtraj-rt"},
        "tensors": entries,
    }


def write(path: Path, params: dict) -> None:
    Path(path).write_text(json.dumps(params, indent=1, sort_keys=False) + "\n")


def _positive(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0


def validate(params: dict, onnx_path: Path | None = None, where: str = PARAMS_FILE) -> dict:
    """The checks of load() on an already parsed file."""
    if not isinstance(params, dict) or params.get("format") != FORMAT:
        raise ParamsError(f"{where}: not a quantization-parameter file of format {FORMAT} "
                          f"(format {params.get('format') if isinstance(params, dict) else None!r})")
    if onnx_path is not None:
        sha = sha256(onnx_path)
        if params.get("onnx_sha256") != sha:
            raise ParamsError(f"{where}: onnx_sha256 {params.get('onnx_sha256')} does not match {onnx_path} "
                              f"(SHA-256 {sha}): calibrate again (python3 -m quant.calibrate)")
    tensors = params.get("tensors")
    if not isinstance(tensors, dict) or not tensors:
        raise ParamsError(f"{where}: no tensors")
    for name, e in tensors.items():
        kind = e.get("kind") if isinstance(e, dict) else None
        if kind is None or "dtype" not in e:
            raise ParamsError(f"{where}: tensor {name}: no kind or dtype")
        if kind in SCALED_KINDS:
            scales = e.get("scales", [e.get("scale")])
            if not isinstance(scales, list) or not scales or not all(_positive(s) for s in scales):
                raise ParamsError(f"{where}: tensor {name} ({kind}, {e['dtype']}): scale must be a positive finite "
                                  f"number, got {e.get('scales', e.get('scale'))!r}")
        if kind == "activation" and e["dtype"] not in ("int8", "int16"):
            raise ParamsError(f"{where}: tensor {name}: activation dtype {e['dtype']!r} is not int8 or int16")
        if kind == "weight" and "codes" in e:
            decode_codes(e["codes"], None, name)
        if kind == "view" and e.get("same_as") not in tensors:
            raise ParamsError(f"{where}: tensor {name}: view of unknown tensor {e.get('same_as')!r}")
    return params


def load(path: Path, onnx_path: Path | None = None) -> dict:
    """The file, checked (see validate); ParamsError names the file and the problem."""
    try:
        params = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ParamsError(f"{path}: cannot read a quantization-parameter file: {err}") from err
    return validate(params, onnx_path, str(path))
