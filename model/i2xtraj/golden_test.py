"""The committed model (models/i2xtraj-rt): card, golden I/O, ONNX Runtime parity."""
import json
import os
from pathlib import Path

import numpy as np
import onnx
import pytest

from i2xtraj import data, export, ort
from i2xtraj import preprocess as pp
from i2xtraj.train import load_checkpoint

MODEL_DIR = Path(os.environ.get("I2X_MODEL_DIR", Path(__file__).resolve().parents[2] / "models" / "i2xtraj-rt"))
CARD = json.loads((MODEL_DIR / export.CARD_FILE).read_text())
GOLDEN = sorted((MODEL_DIR / "golden").glob("scene_*"))


def test_card_describes_exactly_the_graph_inputs_and_outputs():
    model = onnx.load(str(MODEL_DIR / CARD["onnx_file"]))
    onnx.checker.check_model(model, full_check=True)
    graph_in = {v.name: [d.dim_value for d in v.type.tensor_type.shape.dim] for v in model.graph.input}
    graph_out = {v.name: [d.dim_value for d in v.type.tensor_type.shape.dim] for v in model.graph.output}
    assert {i["name"]: i["shape"] for i in CARD["inputs"]} == graph_in
    assert {o["name"]: o["shape"] for o in CARD["outputs"]} == graph_out
    static = {i["name"] for i in CARD["inputs"] if i["static"]}
    assert static == set(pp.GRAPH_INPUTS_STATIC)
    s = CARD["sizes"]
    assert graph_in["agent_feat"] == [s["N_max"], s["T_h"], s["agent_features"]]
    assert graph_out["traj_map"] == [s["N_max"], s["K"], s["T_f"], 2]
    assert graph_in["lane_attr"][0] == s["lanes_count"]
    assert CARD["parameters"] <= 4_000_000 and CARD["opset"] == 17
    assert CARD["onnx_sha256"] == export._sha256(MODEL_DIR / CARD["onnx_file"])


def test_at_least_eight_golden_scenes_and_a_calibration_set_of_256():
    assert len(GOLDEN) >= 8
    calib = np.load(MODEL_DIR / CARD["calibration"]["file"])
    assert calib["rows"].shape[0] >= 256
    assert calib["agent_feat"].shape[0] == calib["rows"].sum()


@pytest.mark.parametrize("folder", GOLDEN, ids=lambda p: p.name)
def test_preprocessing_of_the_raw_scene_reproduces_the_golden_inputs(folder):
    scene = export.read_scene(folder)
    net_sizes = load_checkpoint(MODEL_DIR / export.WEIGHTS_FILE)[0]
    sizes, geo = net_sizes.sizes, net_sizes.geo
    map_t = pp.build_map(scene, sizes, geo)
    inputs = data.graph_inputs(pp.build_frame(scene, map_t, sizes, geo), map_t.inputs)
    golden = export.load_golden_inputs(folder, sizes.n_max)
    for name in pp.GRAPH_INPUTS:
        np.testing.assert_array_equal(inputs[name], golden[name], err_msg=name)


@pytest.mark.parametrize("folder", GOLDEN, ids=lambda p: p.name)
def test_torch_and_onnx_runtime_reproduce_the_golden_outputs(folder):
    if not ort.available():
        export.ensure_ort()
    net, _ = load_checkpoint(MODEL_DIR / export.WEIGHTS_FILE)
    inputs = export.load_golden_inputs(folder, net.sizes.n_max)
    want = ort.read_tensors(folder, "outputs.json")
    torch_out = export.torch_outputs(net, inputs)
    ort_out = ort.run(MODEL_DIR / CARD["onnx_file"], inputs)
    for name, ref in want.items():
        rows = ref.shape[0] if name in export.ROW_TENSORS else None
        for source, got in (("torch", torch_out[name]), ("ort", ort_out[name])):
            got = got[:rows] if rows is not None else got
            # 1e-5 plus 1e-6 of the tensor's largest value (see export.PARITY_RTOL).
            excess = export.parity_excess(got, ref)
            assert excess <= 0, f"{source} {name}: off by {excess} beyond 1e-5 + 1e-6 max|ref|"
