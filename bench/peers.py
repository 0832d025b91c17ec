#!/usr/bin/env python3
"""The generated float model against its peers on the same ONNX graph and the
same inputs at N = 16, 64, 128, 256 agents, single thread, measured in the same
run: ONNX Runtime (npm onnxruntime-node, every graph optimisation) on the ONNX
file i2x-codegen re-sized for that N (the same file the generated code comes
from), and PyTorch eager (OpenBLAS) on the same inputs. Prints each one's
median time per cycle, the ratios, the achieved GFLOP/s against this core's
float matmul ceiling (the best GEMM of bench/matmul_ceiling_bench in the same run,
beside the core's FMA peak), and the memory
report (arena, the planner's lower bound, weights, peak stack of run()).

    /usr/bin/python3 bench/peers.py [--build build/host-native] [--runs 20] [--json FILE]
                                    [--scene sparse|dense]

--scene: the sparse golden scene_01 (8 agents at every size: the default, comparable with
earlier results) or the dense one of bench/dense_scene.py (as many agents as N holds: 244 of
256; build it with --target bench_dense_scenes), for every column.

Build the benchmarks first (cmake --build --preset host-native --target
i2xtraj_rt_bench matmul_ceiling_bench), and install ONNX Runtime once with
scripts/install-ort.sh. The machine may be shared: every peer is timed in this
one run, and medians are reported; compare ratios, not times. Besides wall
time the generated code's CPU time is shown, which other processes on the
machine inflate less.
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

# Every peer single-threaded: OpenBLAS (under numpy and torch) reads these when it loads.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import onnx  # noqa: E402
from onnx import shape_inference  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "model"))
from i2xtraj import export, ort  # noqa: E402
from i2xtraj.train import load_checkpoint  # noqa: E402

MODEL_DIR = REPO / "models" / "i2xtraj-rt"
CARD_N_MAX = json.loads((MODEL_DIR / "model_card.json").read_text())["sizes"]["N_max"]
# 8 agents: every size holds the whole scene (bench/i2xtraj_scene.h uses the same).
SCENE = MODEL_DIR / "golden" / "scene_01"
SIZES = (16, 64, 128, 256)


def matmul_flops(model_path):
    """2 * M * K * N (times the batch) of every MatMul and Gemm, from ONNX shape inference: of the
    whole graph (what ONNX Runtime runs every cycle) and of the nodes that depend on a per-cycle
    input (what the generated run() runs; the map's part is in init())."""
    card = json.loads((MODEL_DIR / "model_card.json").read_text())
    m = shape_inference.infer_shapes(onnx.load(str(model_path)))
    fixed = {t["name"] for t in card["inputs"] if t.get("static")} | {i.name for i in m.graph.initializer}
    shapes = {}
    for v in list(m.graph.input) + list(m.graph.value_info) + list(m.graph.output):
        shapes[v.name] = [d.dim_value for d in v.type.tensor_type.shape.dim]
    for init in m.graph.initializer:
        shapes[init.name] = list(init.dims)
    flops = per_cycle = 0
    for node in m.graph.node:
        is_fixed = all(not i or i in fixed for i in node.input)
        if is_fixed:
            fixed.update(node.output)
        if node.op_type not in ("MatMul", "Gemm"):
            continue
        a, b = shapes.get(node.input[0]), shapes.get(node.input[1])
        out = shapes.get(node.output[0])
        if not a or not b or not out:
            continue
        trans_a = any(at.name == "transA" and at.i for at in node.attribute)
        k = a[-2] if trans_a else a[-1]
        flops += 2 * int(np.prod(out)) * k
        per_cycle += 0 if is_fixed else 2 * int(np.prod(out)) * k
    return flops, per_cycle


def run_json(cmd, env=None):
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout)


def time_generated(build, runs, n, bench="Run", dense=False):
    """Median wall and CPU ms per cycle at N = n, and the memory counters. bench "Run" is run()
    alone (the runtime's cycle: the map's part ran once in init()); "InitAndRun" is init() + run(),
    the whole graph every call as the peers run it."""
    res = run_json([str(build / "bench/i2xtraj_rt_bench"), "--benchmark_format=json",
                    f"--benchmark_filter=BM_I2xTrajRtFloat_{bench}{'Dense' if dense else ''}<I2xTrajRtN{n}>",
                    f"--benchmark_repetitions={runs}", "--benchmark_min_time=0.05"])
    its = [b for b in res["benchmarks"] if b.get("run_type") == "iteration"]
    mem = {k: its[0][k] for k in ("arena_MB", "peak_live_MB", "weights_MB", "stack_KB") if k in its[0]}
    return statistics.median(b["real_time"] for b in its), statistics.median(b["cpu_time"] for b in its), mem


def time_ort(model, inputs, runs):
    if not ort.available():
        subprocess.run(["bash", str(REPO / "scripts/install-ort.sh")], check=True, stdout=subprocess.DEVNULL)
    with tempfile.TemporaryDirectory(prefix="i2x-peers-") as tmp:
        ort.write_tensors(Path(tmp), inputs, "inputs.json")
        env = dict(os.environ, I2X_ORT_NODE_MODULES=str(ort.node_modules()))
        res = run_json(["node", str(REPO / "bench/ort_time.js"), str(model), tmp, str(runs)], env=env)
    return res["median_ms"], res["median_cpu_ms"]


def time_ort_qdq(model, n, inputs, runs):
    """ONNX Runtime on the QDQ export of the same quantization (quant/qdq_export.py: Q/DQ around
    every MatMul/Gemm with quant_params.json's scales, int8 weights per channel; int16-activation
    GEMMs float, which ORT has no int8 kernel for) of this N's ONNX file: (wall ms, CPU ms, summary)."""
    sys.path.insert(0, str(REPO))
    from quant import qdq_export
    with tempfile.TemporaryDirectory(prefix="i2x-qdq-") as tmp:
        qdq = Path(tmp) / f"i2xtraj_rt_n{n}_qdq.onnx"
        summary = qdq_export.export(Path(model), qdq_export.DEFAULT_PARAMS, qdq)
        wall, cpu = time_ort(qdq, inputs, runs)
    return wall, cpu, summary


def print_ort_qdq(results):
    print("ONNX Runtime int8 (QDQ export of quant_params.json, quant/qdq_export.py) beside ORT float, "
          "single thread:")
    print(f"{'N':>6} {'ORT float':>10} {'ORT QDQ':>10} {'QDQ/float':>9} {'CPU: float':>11} {'QDQ':>8} "
          f"{'QDQ/float':>9} {'QDQ/fixed run()':>15} {'CPU':>6}  int8 x int8 GEMMs")
    for r in results:
        print(f"{r['N']:>6} {r['onnxruntime_ms']:>8.2f}ms {r['ort_qdq_ms']:>8.2f}ms "
              f"{r['ort_qdq_ms'] / r['onnxruntime_ms']:>8.2f}x {r['onnxruntime_cpu_ms']:>9.2f}ms "
              f"{r['ort_qdq_cpu_ms']:>6.2f}ms {r['ort_qdq_cpu_ms'] / r['onnxruntime_cpu_ms']:>8.2f}x "
              f"{r['ort_qdq_ms'] / r['fixed_ms']:>14.2f}x {r['ort_qdq_cpu_ms'] / r['fixed_cpu_ms']:>5.2f}x  "
              f"{r['ort_qdq_int8_gemms']} of {r['ort_qdq_gemms']}")


def time_torch(net, inputs, runs):
    for _ in range(3):
        export.torch_outputs(net, inputs)
    times, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        export.torch_outputs(net, inputs)
        times.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
    return statistics.median(times), statistics.median(cpu)


def matmul_ceiling(build):
    """The best GEMM rate of bench/matmul_ceiling_bench in this run (median of 3 per shape and
    library: Eigen's SGEMM and the model's own f32_gemm) and the core's multiply-add peak with every
    operand in registers, in GFLOP/s: (ceiling, name of the best GEMM, FMA peak)."""
    res = run_json([str(build / "bench/matmul_ceiling_bench"), "--benchmark_format=json",
                    "--benchmark_repetitions=3"])
    rates = {}
    for b in res["benchmarks"]:
        if b.get("run_type") == "iteration":
            rates.setdefault(b["run_name"], []).append(b["GFLOP/s"] / 1e9)
    medians = {name: statistics.median(r) for name, r in rates.items()}
    peak = medians.pop("BM_FmaPeak")
    best = max(medians, key=medians.get)
    return medians[best], best, peak


# --- The fixed-point model and the int8 GEMM ceiling (issue 15); kept apart from the
# float peers so other columns (ONNX Runtime QDQ) merge beside them.
def time_fixed(build, runs, n, dense=False):
    """Median wall and CPU ms of the fixed-point model's run() at N = n (the same bench binary and
    inputs as the float column)."""
    res = run_json([str(build / "bench/i2xtraj_rt_bench"), "--benchmark_format=json",
                    f"--benchmark_filter=BM_I2xTrajRtFixed_Run{'Dense' if dense else ''}<I2xTrajRtFixedN{n}>",
                    f"--benchmark_repetitions={runs}", "--benchmark_min_time=0.05"])
    its = [b for b in res["benchmarks"] if b.get("run_type") == "iteration"]
    if not its:
        return None, None
    return statistics.median(b["real_time"] for b in its), statistics.median(b["cpu_time"] for b in its)


def qgemm_ceiling(build):
    """The best integer GEMM rate of bench/qgemm_ceiling_bench at the fixed model's shapes (median of
    3; q_gemm_simd, and oneDNN's s8 matmul where the bench has it), in GOP/s: {activation dtype:
    (rate, shape, variant)} for s8 and s16."""
    binary = build / "bench/qgemm_ceiling_bench"
    if not binary.exists():
        return {}
    res = run_json([str(binary), "--benchmark_format=json", "--benchmark_filter=BM_QGemm(Simd|Dnnl)",
                    "--benchmark_repetitions=3"])
    rates, labels = {}, {}
    for b in res["benchmarks"]:
        if b.get("run_type") == "iteration":
            rates.setdefault(b["run_name"], []).append(b["GOPS"])
            labels[b["run_name"]] = b.get("label", "")
    best = {}
    for name, r in rates.items():
        dtype = "s8" if "_s8/" in name else "s16"
        med = statistics.median(r)
        if dtype not in best or med > best[dtype][0]:
            best[dtype] = (med, name.split("/", 1)[1], labels[name])
    return best


GEMM_OPS = ("MatMul", "I2xMatMul", "Gemm")


def fixed_gemm_work(build, ceiling, runs=10, scene="sparse"):
    """The fixed-point model's GEMM work at N = 256 against the int GEMM ceiling: the ops of every
    q_gemm_simd call in the generated run() (2 * M * N * K, by activation dtype), the CPU time of
    the GEMM operators in bench/i2xtraj_rt_fixed_profile, and the fraction of the int8 ceiling (the
    time the ceiling rate would take over the time taken; also with each dtype at its own ceiling)."""
    import re
    source = build / "models/i2xtraj_rt_fixed_generated/i2xtraj_rt_fixed.cc"
    profile = build / "bench/i2xtraj_rt_fixed_profile"
    if not source.exists() or not profile.exists() or "s8" not in ceiling:
        return None
    text = source.read_text()
    run_part = text[text.index("::run("):]
    ops = {"s8": 0, "s16": 0}
    for ta, m, n, k in re.findall(r"q_gemm_simd<std::int(8|16)_t, std::int\d+_t>\((\d+), (\d+), (\d+),", run_part):
        ops["s" + ta] += 2 * int(m) * int(n) * int(k)
    with tempfile.TemporaryDirectory(prefix="i2x-peers-") as tmp:
        subprocess.run([str(profile), str(runs), "--json", f"{tmp}/p.json", "--scene", scene], check=True,
                       capture_output=True)
        report = json.loads(Path(f"{tmp}/p.json").read_text())
    gemm_ms = sum(o["ms"] for o in report["ops"] if o["op"] in GEMM_OPS)
    total = ops["s8"] + ops["s16"]
    at_int8 = total / (ceiling["s8"][0] * 1e9) * 1e3
    at_own = sum(ops[d] / (ceiling.get(d, ceiling["s8"])[0] * 1e9) * 1e3 for d in ops)
    return {"gemm_gop": total / 1e9, "gemm_gop_s8": ops["s8"] / 1e9, "gemm_gop_s16": ops["s16"] / 1e9,
            "gemm_cpu_ms": gemm_ms, "run_cpu_ms": report["cycle_cpu_ms"],
            "int8_ceiling_ms": at_int8, "fraction_of_int8_ceiling": at_int8 / gemm_ms,
            "fraction_of_dtype_ceilings": at_own / gemm_ms,
            "per_op_ms": {o["op"]: o["ms"] for o in report["ops"]}}


def print_fixed(results, ceiling):
    """The fixed-point column beside float (run(), same run), and the int8 ceiling."""
    rows = [r for r in results if r.get("fixed_ms")]
    if not rows:
        print("fixed-point model: not in this build (i2xtraj_rt_bench without I2X_BENCH_FIXED)")
        return
    print("fixed-point model run() beside float run() (same run, single thread):")
    print(f"{'N':>6} {'float wall':>10} {'fixed wall':>10} {'fixed/float':>11} "
          f"{'float CPU':>10} {'fixed CPU':>10} {'fixed/float':>11}")
    for r in rows:
        print(f"{r['N']:>6} {r['generated_ms']:>8.2f}ms {r['fixed_ms']:>8.2f}ms "
              f"{r['fixed_ms'] / r['generated_ms']:>10.2f}x {r['generated_cpu_ms']:>8.2f}ms "
              f"{r['fixed_cpu_ms']:>8.2f}ms {r['fixed_cpu_ms'] / r['generated_cpu_ms']:>10.2f}x")
    for dtype, (rate, shape, variant) in sorted(ceiling.items()):
        print(f"int GEMM ceiling, {dtype} activations: {rate:.0f} GOP/s ({variant} at {shape})")


def print_fixed_gemm_work(w):
    if w is None:
        print("fixed-point GEMM work: needs bench/i2xtraj_rt_fixed_profile and qgemm_ceiling_bench")
        return
    print(f"fixed-point GEMM work in run() at N = 256: {w['gemm_gop']:.3f} GOP ({w['gemm_gop_s8']:.3f} int8 x int8, "
          f"{w['gemm_gop_s16']:.3f} int16 x int8) in {w['gemm_cpu_ms']:.2f} ms CPU of {w['run_cpu_ms']:.2f} "
          f"(i2xtraj_rt_fixed_profile); at the int8 ceiling {w['int8_ceiling_ms']:.2f} ms: "
          f"{100 * w['fraction_of_int8_ceiling']:.0f} % of the int8 ceiling "
          f"({100 * w['fraction_of_dtype_ceilings']:.0f} % with int16 GEMMs at the int16 ceiling)")


def main():
    import torch
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--build", default=str(REPO / "build/host-native"))
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--sizes", default=",".join(map(str, SIZES)))
    p.add_argument("--json", help="also write the numbers here")
    p.add_argument("--scene", choices=("sparse", "dense"), default="sparse")
    a = p.parse_args()
    build = Path(a.build)
    dense = a.scene == "dense"
    scene_of = (lambda n: build / "bench" / "dense_scenes" / f"dense_{n}") if dense else (lambda n: SCENE)
    if dense and not all((scene_of(int(x)) / "inputs.json").exists() for x in a.sizes.split(",")):
        sys.exit(f"no dense scenes in {build}/bench/dense_scenes: cmake --build {build} --target bench_dense_scenes")
    torch.set_num_threads(1)
    net, _ = load_checkpoint(MODEL_DIR / export.WEIGHTS_FILE)
    ceiling, ceiling_name, fma_peak = matmul_ceiling(build)
    results = []
    for n in (int(x) for x in a.sizes.split(",")):
        # The card's own size is the committed file; the others i2x-codegen --dim N_max=n wrote.
        model = (MODEL_DIR / "i2xtraj_rt.onnx" if n == CARD_N_MAX
                 else build / "models" / f"i2xtraj_rt_n{n}.onnx")
        inputs = export.load_golden_inputs(scene_of(n), n)
        flops, cycle_flops = matmul_flops(model)
        wall, cpu, mem = time_generated(build, a.runs, n, dense=dense)
        whole, whole_cpu, _ = time_generated(build, a.runs, n, "InitAndRun", dense=dense)
        onnxruntime, ort_cpu = time_ort(model, inputs, a.runs)
        torch_ms, torch_cpu = time_torch(net, inputs, a.runs)
        qdq_ms, qdq_cpu, qdq = time_ort_qdq(model, n, inputs, a.runs)
        fixed_ms, fixed_cpu = time_fixed(build, a.runs, n, dense=dense)
        results.append({"N": n, "fixed_ms": fixed_ms, "fixed_cpu_ms": fixed_cpu,
                        "generated_ms": wall, "generated_cpu_ms": cpu,
                        "generated_whole_graph_ms": whole, "generated_whole_graph_cpu_ms": whole_cpu,
                        "ort_over_generated_whole_graph": onnxruntime / whole,
                        "ort_over_generated_whole_graph_cpu": ort_cpu / whole_cpu, "onnxruntime_ms": onnxruntime,
                        "onnxruntime_cpu_ms": ort_cpu, "torch_ms": torch_ms, "torch_cpu_ms": torch_cpu,
                        "ort_qdq_ms": qdq_ms, "ort_qdq_cpu_ms": qdq_cpu, "ort_qdq_int8_gemms": qdq["int8_x_int8"],
                        "ort_qdq_gemms": qdq["gemms"],
                        "matmul_gflop": flops / 1e9, "cycle_matmul_gflop": cycle_flops / 1e9,
                        "achieved_gflops": cycle_flops / (wall * 1e-3) / 1e9,
                        "achieved_gflops_cpu": cycle_flops / (cpu * 1e-3) / 1e9,
                        "ort_gflops": flops / (onnxruntime * 1e-3) / 1e9,
                        "ort_gflops_cpu": flops / (ort_cpu * 1e-3) / 1e9,
                        "ort_over_generated": onnxruntime / wall, "torch_over_generated": torch_ms / wall,
                        "ort_over_generated_cpu": ort_cpu / cpu, "torch_over_generated_cpu": torch_cpu / cpu, **mem})
    qceiling = qgemm_ceiling(build)
    print(f"I2XTraj-RT one cycle, single thread, median of {a.runs}; scene {a.scene} "
          f"({SCENE.name if not dense else 'bench/dense_scene.py'}); "
          f"matmul ceiling {ceiling:.0f} GFLOP/s (the best GEMM measured, {ceiling_name}; "
          f"FMA peak with operands in registers {fma_peak:.0f} GFLOP/s)")
    for kind, suffix in (("wall time", ""), ("CPU time", "_cpu")):
        print(f"{kind}:")
        print(f"{'N':>6} {'generated':>10} {'ORT':>10} {'PyTorch':>10} {'ORT/gen':>8} {'torch/gen':>9} "
              f"{'whole graph':>11} {'ORT/whole':>9} "
              f"{'GFLOP gen/ORT':>14} {'GFLOP/s gen':>12} {'ORT':>6}  (of the {ceiling:.0f} GFLOP/s ceiling)")
        for r in results:
            g, o, t, w = (r[name + suffix + "_ms"]
                          for name in ("generated", "onnxruntime", "torch", "generated_whole_graph"))
            rate, ort_rate = r["achieved_gflops" + suffix], r["ort_gflops" + suffix]
            print(f"{r['N']:>6} {g:>8.2f}ms {o:>8.2f}ms {t:>8.2f}ms {o / g:>7.2f}x {t / g:>8.2f}x "
                  f"{w:>9.2f}ms {o / w:>8.2f}x "
                  f"{r['cycle_matmul_gflop']:>6.3f}/{r['matmul_gflop']:.3f} {rate:>7.1f} {100 * rate / ceiling:>3.0f}% "
                  f"{ort_rate:>6.1f} {100 * ort_rate / ceiling:>3.0f}%")
    print("generated = run(), the runtime's cycle (the map's part of the graph runs once, in init()); "
          "whole graph = init() + run(), the work ONNX Runtime and PyTorch do in every call")
    print_fixed(results, qceiling)
    gemm_work = fixed_gemm_work(build, qceiling, scene=a.scene)
    print_fixed_gemm_work(gemm_work)
    print_ort_qdq(results)
    print("memory of the generated model:")
    for r in results:
        total = r["arena_MB"] + r["weights_MB"]
        print(f"  N = {r['N']:>3}: arena {r['arena_MB']:.2f} MB (planner lower bound {r['peak_live_MB']:.2f} MB) "
              f"+ weights {r['weights_MB']:.2f} MB = {total:.2f} MB; peak stack of run() {r['stack_KB']:.1f} KB")
    if a.json:
        Path(a.json).write_text(json.dumps({"ceiling_gflops": ceiling, "ceiling_benchmark": ceiling_name,
                                            "fma_peak_gflops": fma_peak,
                                            "int_gemm_ceiling_gops": {d: v[0] for d, v in qceiling.items()},
                                            "fixed_gemm_work": gemm_work,
                                            "scene": SCENE.name if not dense else "dense", "runs": a.runs,
                                            "sizes": results}, indent=1) + "\n")


if __name__ == "__main__":
    main()
