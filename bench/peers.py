#!/usr/bin/env python3
"""The generated float model against its peers on the same ONNX file and the
same inputs, single thread, measured in the same run: ONNX Runtime (npm
onnxruntime-node, every graph optimisation) and PyTorch eager (OpenBLAS). Prints
each one's median time per cycle, the ratios, and the achieved GFLOP/s against
this core's float matmul ceiling (bench/matmul_ceiling_bench, 512^3 SGEMM).

    /usr/bin/python3 bench/peers.py [--build build/host-native] [--runs 20]

Build the benchmarks first (cmake --build --preset host-native), and install ONNX
Runtime once with scripts/install-ort.sh. The machine may be shared: every peer
is timed in this one run, and medians are reported; compare ratios, not times.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnx
from onnx import shape_inference

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "model"))
from i2xtraj import export, ort  # noqa: E402
from i2xtraj.train import load_checkpoint  # noqa: E402

MODEL_DIR = REPO / "models" / "i2xtraj-rt"
SCENE = MODEL_DIR / "golden" / "scene_00"


def matmul_flops(model_path):
    """2 * M * K * N (times the batch) of every MatMul and Gemm, from ONNX shape inference."""
    m = shape_inference.infer_shapes(onnx.load(str(model_path)))
    shapes = {}
    for v in list(m.graph.input) + list(m.graph.value_info) + list(m.graph.output):
        shapes[v.name] = [d.dim_value for d in v.type.tensor_type.shape.dim]
    for init in m.graph.initializer:
        shapes[init.name] = list(init.dims)
    flops = 0
    for node in m.graph.node:
        if node.op_type not in ("MatMul", "Gemm"):
            continue
        a, b = shapes.get(node.input[0]), shapes.get(node.input[1])
        out = shapes.get(node.output[0])
        if not a or not b or not out:
            continue
        trans_a = any(at.name == "transA" and at.i for at in node.attribute)
        k = a[-2] if trans_a else a[-1]
        flops += 2 * int(np.prod(out)) * k
    return flops


def run_json(cmd, env=None):
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout)


def time_generated(build, runs):
    res = run_json([str(build / "bench/i2xtraj_rt_bench"), "--benchmark_format=json",
                    f"--benchmark_repetitions={runs}", "--benchmark_min_time=0.05"])
    times = [b["real_time"] for b in res["benchmarks"] if b.get("run_type") == "iteration"]
    return statistics.median(times)


def time_ort(inputs, runs):
    if not ort.available():
        subprocess.run(["bash", str(REPO / "scripts/install-ort.sh")], check=True, stdout=subprocess.DEVNULL)
    with tempfile.TemporaryDirectory(prefix="i2x-peers-") as tmp:
        ort.write_tensors(Path(tmp), inputs, "inputs.json")
        env = dict(os.environ, I2X_ORT_NODE_MODULES=str(ort.node_modules()))
        res = run_json(["node", str(REPO / "bench/ort_time.js"), str(MODEL_DIR / "i2xtraj_rt.onnx"), tmp,
                        str(runs)], env=env)
    return res["median_ms"]


def time_torch(inputs, runs):
    import torch
    torch.set_num_threads(1)
    net, _ = load_checkpoint(MODEL_DIR / export.WEIGHTS_FILE)
    for _ in range(3):
        export.torch_outputs(net, inputs)
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        export.torch_outputs(net, inputs)
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def matmul_ceiling(build):
    res = run_json([str(build / "bench/matmul_ceiling_bench"), "--benchmark_format=json",
                    "--benchmark_filter=512/512/512", "--benchmark_repetitions=3"])
    rates = [b["GFLOP/s"] for b in res["benchmarks"] if b.get("run_type") == "iteration"]
    return statistics.median(rates) / 1e9


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--build", default=str(REPO / "build/host-native"))
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--json", help="also write the numbers here")
    a = p.parse_args()
    build = Path(a.build)
    net_n_max = 256
    inputs = export.load_golden_inputs(SCENE, net_n_max)
    flops = matmul_flops(MODEL_DIR / "i2xtraj_rt.onnx")

    generated = time_generated(build, a.runs)
    onnxruntime = time_ort(inputs, a.runs)
    torch_ms = time_torch(inputs, a.runs)
    ceiling = matmul_ceiling(build)
    achieved = flops / (generated * 1e-3) / 1e9
    rows = [("generated (i2x-codegen, float)", generated), ("ONNX Runtime 1 thread", onnxruntime),
            ("PyTorch eager 1 thread", torch_ms)]
    print(f"I2XTraj-RT, N_max = {net_n_max}, one cycle, median of {a.runs}")
    for name, ms in rows:
        print(f"  {name:34s} {ms:9.2f} ms   {ms / generated:5.2f}x the generated time")
    print(f"  speed-up of the generated code: {onnxruntime / generated:.2f}x over ONNX Runtime, "
          f"{torch_ms / generated:.2f}x over PyTorch")
    print(f"  matmul work {flops / 1e9:.2f} GFLOP per cycle: generated code achieves {achieved:.1f} GFLOP/s, "
          f"{100 * achieved / ceiling:.0f} % of this core's {ceiling:.0f} GFLOP/s SGEMM ceiling")
    if a.json:
        Path(a.json).write_text(json.dumps({"generated_ms": generated, "onnxruntime_ms": onnxruntime,
                                            "torch_ms": torch_ms, "matmul_gflop": flops / 1e9,
                                            "ceiling_gflops": ceiling, "achieved_gflops": achieved}, indent=1))


if __name__ == "__main__":
    main()
