"""ONNX Runtime (npm onnxruntime-node) from Python, through ort_run.js and raw tensor files."""
from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path
from typing import Dict

import numpy as np

REPO = Path(__file__).resolve().parents[2]
RUNNER = Path(__file__).with_name("ort_run.js")
DTYPES = {"float32": np.float32, "int64": np.int64}


def node_modules() -> Path:
    """The ORT install of scripts/install-ort.sh (run it once first)."""
    return REPO / ".deps" / "ort" / "node_modules"


def available() -> bool:
    return (node_modules() / "onnxruntime-node" / "package.json").exists()


def write_tensors(folder: Path, tensors: Dict[str, np.ndarray], manifest: str, prefix: str = "") -> None:
    """Raw little-endian tensors plus a JSON manifest [{name, dtype, shape, file}]."""
    folder.mkdir(parents=True, exist_ok=True)
    specs = []
    for name, value in tensors.items():
        value = np.ascontiguousarray(value)
        dtype = str(value.dtype)
        if dtype not in DTYPES:
            raise ValueError(f"tensor {name}: dtype {dtype} not float32/int64")
        file = f"{prefix}{name}.bin"
        value.astype(value.dtype.newbyteorder("<")).tofile(folder / file)
        specs.append({"name": name, "dtype": dtype, "shape": list(value.shape), "file": file})
    (folder / manifest).write_text(json.dumps(specs, indent=1))


def read_tensors(folder: Path, manifest: str) -> Dict[str, np.ndarray]:
    out = {}
    for spec in json.loads((folder / manifest).read_text()):
        raw = np.fromfile(folder / spec["file"], dtype=np.dtype(DTYPES[spec["dtype"]]).newbyteorder("<"))
        out[spec["name"]] = raw.reshape(spec["shape"]).astype(DTYPES[spec["dtype"]])
    return out


def run(model_path: Path, inputs: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
    if not available():
        raise RuntimeError("ONNX Runtime missing: run scripts/install-ort.sh")
    with tempfile.TemporaryDirectory(prefix="i2x-ort-") as tmp:
        folder = Path(tmp)
        write_tensors(folder, inputs, "inputs.json")
        env = {"I2X_ORT_NODE_MODULES": str(node_modules()), "PATH": "/usr/bin:/bin:/usr/local/bin"}
        proc = subprocess.run(["node", str(RUNNER), str(model_path), str(folder)], capture_output=True, text=True,
                              env=env, timeout=300)
        if proc.returncode != 0:
            raise RuntimeError(f"ort_run.js failed: {proc.stderr.strip()}")
        return read_tensors(folder, "outputs.json")
