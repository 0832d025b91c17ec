#!/usr/bin/python3
"""run() of the foreign-export family (codegen/tests/foreign/export_family.py)
against ONNX Runtime (npm onnxruntime-node, 1 thread, every graph
optimisation) on the same ONNX files and inputs, in the same run. Prints per
member the median wall and CPU time of each and ORT / run().

    /usr/bin/python3 bench/foreign_peers.py [--build build/host-release] [--runs 20] [--json FILE]

Build first: cmake --build --preset host-release --target foreign_family_bench.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "model"))
from i2xtraj import ort  # noqa: E402


def run_json(cmd, env=None):
    return json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True, env=env).stdout)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--build", default=str(REPO / "build/host-release"))
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--json")
    a = p.parse_args()
    build = Path(a.build)
    family = build / "codegen/tests/foreign/family"
    if not ort.available():
        subprocess.run(["bash", str(REPO / "scripts/install-ort.sh")], check=True, stdout=subprocess.DEVNULL)
    res = run_json([str(build / "bench/foreign_family_bench"), "--benchmark_format=json",
                    "--benchmark_repetitions=5", "--benchmark_min_time=0.05"])
    gen = {}
    for b in res["benchmarks"]:
        if b.get("run_type") == "iteration":
            gen.setdefault(b["run_name"].split("/")[1], []).append((b["real_time"] / 1e3, b["cpu_time"] / 1e3))
    env = dict(os.environ, I2X_ORT_NODE_MODULES=str(ort.node_modules()))
    rows = []
    for name in (family / "members.txt").read_text().split():
        o = run_json(["node", str(REPO / "bench/ort_time.js"), str(family / f"{name}.onnx"), str(family / name),
                      str(a.runs)], env=env)
        wall = statistics.median(t[0] for t in gen[name])
        cpu = statistics.median(t[1] for t in gen[name])
        rows.append({"member": name, "run_ms": wall, "run_cpu_ms": cpu, "ort_ms": o["median_ms"],
                     "ort_cpu_ms": o["median_cpu_ms"], "ort_over_run": o["median_ms"] / wall,
                     "ort_over_run_cpu": o["median_cpu_ms"] / cpu})
    print(f"{'member':>16} {'run()':>9} {'ORT':>9} {'ORT/run':>8} {'run() CPU':>10} {'ORT CPU':>9} {'ratio':>6}")
    for r in rows:
        print(f"{r['member']:>16} {r['run_ms']:>7.3f}ms {r['ort_ms']:>7.3f}ms {r['ort_over_run']:>7.2f}x "
              f"{r['run_cpu_ms']:>8.3f}ms {r['ort_cpu_ms']:>7.3f}ms {r['ort_over_run_cpu']:>5.2f}x")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
