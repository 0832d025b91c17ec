"""The generated C++ models through cpp_models.py (what `evaluate --cpp` scores), on the committed
golden scenes (held-out intersections) and the sim sample's test windows (sim/sample):

- the generated float model gives PyTorch's outputs (the exporter's parity bound, mode order equal);
- the generated fixed-point model's metrics stay within bounds of the float model's (below);
- the runner's errors are clear (missing binary, a size it does not have, a short payload).

ctest (`model_cpp_models_test`, tests/eval/CMakeLists.txt) sets I2X_EVAL_RUNNER to the build's
runner; run by hand, it uses build/host-release's or skips naming the build command.
"""
import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from i2xtraj import cpp_models, data, datasets, export
from i2xtraj import preprocess as pp
from i2xtraj.metrics import Accumulator
from i2xtraj.train import load_checkpoint

REPO = Path(__file__).resolve().parents[2]
MODEL_DIR = REPO / "models" / "i2xtraj-rt"

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def models():
    if not os.environ.get("I2X_EVAL_RUNNER") and not cpp_models.DEFAULT_RUNNER.exists():
        pytest.skip(f"no runner: {cpp_models.BUILD_HINT}")
    with cpp_models.CppModels() as m:
        yield m


@pytest.fixture(scope="module")
def net():
    return load_checkpoint(MODEL_DIR / export.WEIGHTS_FILE)[0]


@pytest.fixture(scope="module")
def windows(net):
    """(inputs at the window's rows, ground truth [rows, T_f, 2], scored [rows]) of the 8 golden
    scenes (raw scene -> preprocessing) and the sim sample's 6 test windows."""
    out = []
    card = json.loads((MODEL_DIR / export.CARD_FILE).read_text())
    for info in card["golden"]["scenes"]:
        scene = export.read_scene(MODEL_DIR / "golden" / info["folder"])
        map_t = pp.build_map(scene, net.sizes, net.geo)
        f = pp.build_frame(scene, map_t, net.sizes, net.geo, now=info["now_step"])
        rows = int(f["meta_exists"].sum())
        inputs = {k: (v[:rows] if k in cpp_models.ROW_TENSORS else v)
                  for k, v in data.graph_inputs(f, map_t.inputs).items()}
        out.append((inputs, f["target_map"][:rows], _scored(f)[:rows]))
    split = datasets.load_split(str(REPO / "sim" / "sample"), "test")
    for smp in data.make_samples(split.scenes, net.sizes, net.geo):
        out.append((data.graph_inputs(smp.frame, smp.map_t.inputs), smp.frame["target_map"], _scored(smp.frame)))
    return out


def _scored(f):
    return (f["meta_exists"] > 0) & (f["target_mask"].min(axis=1) > 0)


def test_generated_float_gives_pytorchs_outputs(models, net, windows):
    sizes = set()
    for inputs, _, _ in windows[:8] + windows[8::3]:
        full, rows, size = models.padded(inputs)
        sizes.add(size)
        ref = export.torch_outputs(net, full)
        got = models.run("float", inputs, trim=False)
        for name in ("traj_map", "traj_local", "agent_probs", "scene_probs"):
            assert export.parity_excess(got[name], ref[name]) <= 0, (name, size, np.abs(got[name] - ref[name]).max())
        np.testing.assert_array_equal(got["mode_order"], ref["mode_order"])
        assert got["index_errors"] == 0
    assert len(sizes) >= 2  # more than one generated size's code ran (16 and 64 here)


# Bounds: issue 19's target itself (each displacement metric within 2 % relative of the generated
# float model, MR within 1 point). The held-out report (models/i2xtraj-rt/cpp_eval/report.md) meets
# it with margin on far more windows; here (32 windows, 313 scored agents, one agent's miss 0.32
# points) the measured differences are at most 0.5 % and 0 points.
REL_BOUND = 0.02
MR_POINTS = 1.0


def test_generated_fixed_within_bounds_of_float(models, windows):
    acc = {"float": Accumulator(), "fixed": Accumulator()}
    for inputs, target, scored in windows:
        for numeric, a in acc.items():
            out = models.run(numeric, inputs)
            assert out["saturated_inputs"] == 0 and out["index_errors"] == 0
            a.add_scene(out["traj_map"], target, scored)
    fl, fx = acc["float"].result(), acc["fixed"].result()
    for m in ("minADE", "minFDE", "minJointADE", "minJointFDE"):
        assert abs(fx[m] - fl[m]) <= REL_BOUND * fl[m], (m, fx[m], fl[m])
    assert 100 * abs(fx["MR"] - fl["MR"]) <= MR_POINTS, (fx["MR"], fl["MR"])
    assert fl["agents"] == fx["agents"] >= 300


def test_a_missing_runner_says_how_to_build_it(tmp_path):
    with pytest.raises(ValueError, match="cmake --build --preset host-release.*i2xtraj_eval_runner"):
        cpp_models.find_runner(tmp_path / "nope")
    proc = subprocess.run([sys.executable, "-m", "i2xtraj", "evaluate",
                           "--checkpoint", str(MODEL_DIR / export.WEIGHTS_FILE), "--data", str(REPO / "sim" / "sample"), "--out", str(tmp_path / "out"), "--cpp",
                           "--cpp-runner", str(tmp_path / "nope")], capture_output=True, text=True, timeout=120,
                          cwd=REPO / "model")
    assert proc.returncode == 1 and "i2xtraj evaluate: the generated-model runner" in proc.stderr, proc.stderr
    assert "--target i2xtraj_eval_runner" in proc.stderr and not (tmp_path / "out").exists()


def test_the_runner_refuses_a_size_it_lacks_and_a_wrong_payload_then_goes_on(models, windows):
    with pytest.raises(ValueError, match="more than the largest generated size"):
        models.size_for(models.sizes[-1] + 1)
    for n, payload in ((17, b"\0" * 8), (models.sizes[0], b"\0" * 12)):
        models.proc.stdin.write(b"I2XR" + struct.pack("=IIQ", 1, n, len(payload)) + payload)
        models.proc.stdin.flush()
        assert struct.unpack("=I", models._read(4))[0] == 1
        (length,) = struct.unpack("=I", models._read(4))
        message = models._read(length).decode()
        assert ("no generated size N = 17" in message) if n == 17 else ("payload of 12 bytes" in message)
    out = models.run("fixed", windows[0][0])  # the stream is still in step
    assert out["traj_map"].shape[0] == windows[0][0]["agent_feat"].shape[0]
