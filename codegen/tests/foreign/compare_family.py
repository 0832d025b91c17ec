#!/usr/bin/python3
"""The foreign-export family's generated code against ONNX Runtime (npm
onnxruntime-node, one thread): per member, max |run() - ORT| over y must be
at most 1e-5, and every Softmax of a member in FUSED must be fused (the
generator's report says why not). Prints one line per member.

    compare_family.py --family DIR --runner foreign_family_run --build DIR
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO / "model"))
from i2xtraj import ort  # noqa: E402

TOLERANCE = 1e-5
# Members whose every attention the generator must fuse.
FUSED = {"gat_exporter", "gat_heads_keys", "gat_heads_where", "gat_keepdim", "transformer"}


def report(build, name):
    """The report's attention lines (fused or why not) and its canonicalisation lines."""
    path = Path(build) / f"foreign_{name}_generated" / f"foreign_{name}_report.json"
    r = json.loads(path.read_text())
    return r["attention"], r.get("attention_canonicalised", [])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--family", required=True)
    p.add_argument("--runner", required=True)
    p.add_argument("--build", required=True, help="folder holding foreign_<name>_generated/")
    a = p.parse_args()
    if not ort.available():
        subprocess.run(["bash", str(REPO / "scripts/install-ort.sh")], check=True, stdout=subprocess.DEVNULL,
                       stdin=subprocess.DEVNULL)
    family = Path(a.family)
    failures = []
    for name in (family / "members.txt").read_text().split():
        inputs = ort.read_tensors(family / name, "inputs.json")
        expected = ort.run(family / f"{name}.onnx", inputs)["y"]
        with tempfile.TemporaryDirectory(prefix="i2x-foreign-") as tmp:
            subprocess.run([a.runner, name, str(family / name), tmp], check=True)
            got = np.fromfile(Path(tmp) / "y.bin", dtype="<f4").reshape(expected.shape)
        err = float(np.abs(got.astype(np.float64) - expected).max())
        attention, canonicalised = report(a.build, name)
        fused = sum(": fused" in line for line in attention)
        print(f"{name:>16}: max |run() - ORT| {err:.2e}; attention {fused} of {len(attention)} fused")
        for line in attention + canonicalised:
            print(f"{'':>18}{line}")
        if not np.isfinite(err) or err > TOLERANCE:
            failures.append(f"{name}: max abs error {err:.3e} > {TOLERANCE}")
        if name in FUSED and fused != len(attention):
            failures.append(f"{name}: {len(attention) - fused} attention(s) not fused")
    for f in failures:
        print("FAIL", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
