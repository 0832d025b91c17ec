"""End to end against PyTorch: the committed recording through `i2x-rsu replay`
with the generated model, three cycles' model inputs dumped (--dump-inputs),
the PyTorch model (models/i2xtraj-rt/i2xtraj_rt.pt) run on those inputs, and
its predictions compared with the decoded payloads of the same cycles.

Bounds: both payload codings quantise every point to resolution_mm (100 mm),
the default Curve coding against the curve it sends, the Modes coding (a
second replay with --payload-coding modes) along a closed loop, so per axis
|payload - torch| <= resolution / 2 + 1e-3 m (the quantisation plus the
issue's 1e-3 m). Torch's own outputs put through the same quantiser (for
Curve: the decoded curve, evaluated in integers as curve_coding.h defines)
must give bit-identical points except where the generated model and torch
straddle a rounding edge; the fractions are printed.

The same cycles are also rebuilt in Python with preprocess.py from the
recording's CSVs. The runtime reads the lights from the controller's CAN log,
Python from traffic_lights.csv; the CAN log carries only the current colour
and its end, so the colour after next and its time (r1) come from durations
the runtime learns or reads from the CSV's first rows (signal_heads.h), and a
CAN frame of step k arrives 0.25 ms after step k's perception frame, so the
runtime sees step k-1's colour counted down by 0.1 s. Light inputs are
therefore compared separately and reported; every other input must agree to
1e-5 (indices and masks exactly).
"""
import json
import math
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

RSU = os.environ["I2X_RSU"]
INSPECT = os.environ["I2X_INSPECT"]
SOURCE = Path(os.environ["I2X_SOURCE_DIR"])
sys.path.insert(0, str(SOURCE / "model"))

from i2xtraj import export, ort  # noqa: E402
from i2xtraj import preprocess as pp  # noqa: E402
from i2xtraj import scene_types  # noqa: E402,F401  (puts sim/ on the path)
from i2xtraj.train import load_checkpoint  # noqa: E402
from i2xsim import recording  # noqa: E402

RECORDING = SOURCE / "sim/sample/recordings/demo_medium_0_sparse_r0"
MODEL_DIR = SOURCE / "models/i2xtraj-rt"
CYCLES = [50, 150, 300]
MTU = 1200
RESOLUTION_M = 0.1
BOUND_M = RESOLUTION_M / 2 + 1e-3
LIGHT_INPUTS = {"light_time", "light_mask", "light_edge"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("model_replay")
    capture, stats, dump = out / "payloads.cap", out / "stats.json", out / "dump"
    # An offline check of the numbers: the deadline is lifted so that every
    # cycle runs the model however loaded the host is.
    done = subprocess.run(
        [RSU, "replay", "--recording", str(RECORDING), "--capture", str(capture),
         "--stats-json", str(stats), "--quiet", "--predictor", "model",
         "--deadline-ms", "3600000", "--max-cycles", str(max(CYCLES) + 1),
         "--dump-inputs", str(dump), "--dump-cycles", ",".join(map(str, CYCLES))],
        capture_output=True, text=True, timeout=1500)
    assert done.returncode == 0, done.stderr
    lines = subprocess.run([INSPECT, "payload", str(capture)], capture_output=True, text=True,
                           check=True, timeout=300).stdout.splitlines()
    records = [json.loads(line) for line in lines]
    net, _ = load_checkpoint(MODEL_DIR / export.WEIGHTS_FILE)
    # The same cycles in the Modes coding (the model's outputs are the same).
    modes_capture = out / "modes.cap"
    done = subprocess.run(
        [RSU, "replay", "--recording", str(RECORDING), "--capture", str(modes_capture),
         "--quiet", "--predictor", "model", "--deadline-ms", "3600000",
         "--max-cycles", str(max(CYCLES) + 1), "--payload-coding", "modes"],
        capture_output=True, text=True, timeout=1500)
    assert done.returncode == 0, done.stderr
    lines = subprocess.run([INSPECT, "payload", str(modes_capture)], capture_output=True,
                           text=True, check=True, timeout=300).stdout.splitlines()
    modes_records = [json.loads(line) for line in lines][:-1]
    return {"stdout": done.stdout, "stats": json.load(open(stats)), "records": records[:-1],
            "modes_records": modes_records, "summary": records[-1]["summary"], "dump": dump,
            "net": net}


def test_every_cycle_ran_the_model_and_every_fragment_verifies(run):
    s = run["stats"]
    assert s["cycles"] == max(CYCLES) + 1
    assert s["model_cycles"] == s["cycles"]
    assert s["model"]["runs"] == s["cycles"] and s["model"]["index_errors"] == 0
    assert run["summary"]["rejected"] == 0 and not run["summary"]["truncated_tail"]
    assert run["summary"]["records"] == s["payload"]["fragments"]
    for r in run["records"]:
        assert r["status"] == "accepted"
        assert r["bytes"] <= MTU
        assert r["horizon_steps"] == 50 and r["resolution_m"] == pytest.approx(RESOLUTION_M)


def quantise(points, x_cm, y_cm, res_mm=100):
    """The encoder's closed loop (io/payload/src/wire_units.h): deltas from the
    reconstructed point, rounded half away from zero, in double."""
    def rnd(v):
        return math.floor(abs(v) + 0.5) * (1 if v >= 0 else -1)
    x_mm, y_mm = x_cm * 10, y_cm * 10
    out = []
    for px, py in points:
        dx = max(-128, min(127, rnd((float(np.float32(px)) * 1000.0 - x_mm) / res_mm)))
        dy = max(-128, min(127, rnd((float(np.float32(py)) * 1000.0 - y_mm) / res_mm)))
        x_mm += dx * res_mm
        y_mm += dy * res_mm
        out.append((x_mm, y_mm))
    return out


def curve_quantise(points, x_cm, y_cm, curve, res_mm=100):
    """The Curve coding (io/payload/src/curve_coding.h): the sent curve in
    integers (bezier_mm), each point's residual from it rounded half up."""
    d, n = curve["degree"], len(points)
    binom = [[1], [1, 1], [1, 2, 1], [1, 3, 3, 1]][d]

    def floor_div(a, b):
        return a // b  # Python floors, as the C++ does

    def curve_mm(control, j):
        if d == 0:
            return 0
        num = sum(binom[i] * control[i] * j**i * (n - j)**(d - i) for i in range(1, d + 1))
        den = n**d
        q = floor_div(num, den)
        return q * res_mm + floor_div(2 * (num - q * den) * res_mm + den, 2 * den)

    out = []
    for j, (px, py) in enumerate(points, start=1):
        pt = []
        for p, origin, control in ((px, x_cm * 10, curve["control_x"]),
                                   (py, y_cm * 10, curve["control_y"])):
            c = curve_mm(control, j)
            target = (float(np.float32(p)) * 1000.0 - origin) / res_mm
            r = math.floor(target - c / res_mm + 0.5)
            pt.append(origin + c + r * res_mm)
        out.append(tuple(pt))
    return out


@pytest.mark.parametrize("coding", ["curve", "modes"])
def test_payloads_match_pytorch_on_the_dumped_inputs(run, coding):
    by_cycle = defaultdict(list)
    for r in run["records" if coding == "curve" else "modes_records"]:
        assert r["path_coding"] == coding
        by_cycle[r["cycle"]].append(r)
    worst, identical, total, worst_model = 0.0, 0, 0, 0.0
    for cycle in CYCLES:
        folder = run["dump"] / f"cycle_{cycle}"
        meta = json.loads((folder / "cycle.json").read_text())
        inputs = export.load_golden_inputs(folder, run["net"].sizes.n_max)
        torch_out = export.torch_outputs(run["net"], inputs)
        rows = meta["rows"]
        traj = torch_out["traj_map"][:rows]  # [rows, K, T_f, 2], joint scenes sorted
        generated = ort.read_tensors(folder, "outputs.json")["traj_map"]
        worst_model = max(worst_model, float(np.abs(generated - traj).max()))
        row_of = {tid: i for i, tid in enumerate(meta["agent_ids"])}
        agents = {a["track_id"]: a for r in by_cycle[cycle] for a in r["agents"]}
        assert set(row_of) <= set(agents), f"cycle {cycle}: a present agent was not sent"
        scene = np.asarray(by_cycle[cycle][0]["scene_probabilities"])
        np.testing.assert_allclose(scene, torch_out["scene_probs"], atol=1 / 255 / 2 + 1e-5)
        for tid, row in row_of.items():
            a = agents[tid]
            x_cm, y_cm = round(a["x"] * 100), round(a["y"] * 100)
            assert len(a["modes"]) == traj.shape[1]
            for mode in a["modes"]:
                k = mode["scene"]
                assert mode["stride"] == 1
                want = traj[row, k]
                got = np.asarray(mode["points"], np.float64)
                worst = max(worst, float(np.abs(got - want).max()))
                assert np.all(np.abs(got - want) <= BOUND_M), f"cycle {cycle} track {tid} scene {k}"
                assert mode["probability"] == pytest.approx(
                    float(torch_out["agent_probs"][row, k]), abs=1 / 255 / 2 + 1e-5)
                ref = (curve_quantise(want, x_cm, y_cm, mode["curve"]) if coding == "curve"
                       else quantise(want, x_cm, y_cm))
                for (gx, gy), (rx, ry) in zip(got, ref):
                    identical += int(round(gx * 1000) == rx and round(gy * 1000) == ry)
                    total += 1
    assert total > 0
    print(f"\n{coding} payload vs torch on cycles {CYCLES}: max |d| {worst:.4f} m per axis (bound "
          f"{BOUND_M} m); generated model vs torch {worst_model:.2e} m; "
          f"{identical}/{total} points ({100.0 * identical / total:.2f} %) bit-identical "
          f"to torch's outputs through the encoder's quantiser")
    assert identical / total > 0.99


def test_dumped_inputs_match_preprocess_py_on_the_recording(run):
    net = run["net"]
    sizes, geo = net.sizes, net.geo
    scene = recording.load(RECORDING, observed=True)
    map_t = pp.build_map(scene, sizes, geo)
    report = []
    for cycle in CYCLES:
        folder = run["dump"] / f"cycle_{cycle}"
        meta = json.loads((folder / "cycle.json").read_text())
        got = export.load_golden_inputs(folder, sizes.n_max)
        frame = pp.build_frame(scene, map_t, sizes, geo, now=cycle)
        want = {**map_t.inputs, **frame}
        ids = [int(i) for i in frame["meta_agent_ids"] if i >= 0]
        assert ids == meta["agent_ids"], f"cycle {cycle}: agents differ"
        for name in pp.GRAPH_INPUTS:
            diff = np.abs(got[name].astype(np.float64) - want[name].astype(np.float64))
            if name in LIGHT_INPUTS:
                report.append(f"cycle {cycle} {name}: max |d| {diff.max():.3g}, "
                              f"{int((diff > 1e-5).sum())} of {diff.size} values beyond 1e-5")
                continue
            exact = "index" in name or "mask" in name
            assert diff.max() <= (0.0 if exact else 1e-5), f"cycle {cycle} {name}: {diff.max()}"
        # The heads' stop lines and directions are the same on both paths.
        np.testing.assert_array_equal(got["light_dir"], want["light_dir"])
    print("\nlight inputs, CAN (runtime) vs traffic_lights.csv (preprocess.py):\n  " +
          "\n  ".join(report))
