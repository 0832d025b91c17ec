"""quant/qdq_export.py: the QDQ ONNX file of the committed quantization (ONNX Runtime's int8 peer)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import numpy_helper

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from quant import params, qdq_export  # noqa: E402

MODEL = REPO / "models" / "i2xtraj-rt"
ONNX = MODEL / "i2xtraj_rt.onnx"
PARAMS = MODEL / params.PARAMS_FILE
TENSORS = json.loads(PARAMS.read_text())["tensors"]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("qdq") / "qdq.onnx"
    summary = qdq_export.export(ONNX, PARAMS, out, "weight-dq")
    return onnx.load(str(out)), summary


def test_every_gemm_reads_int8_weights_per_channel_and_its_int8_activations_quantized(exported):
    model, summary = exported
    inits = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
    producer = {o: n for n in model.graph.node for o in n.output}
    gemms = [n for n in model.graph.node if n.op_type in ("MatMul", "Gemm")]
    assert summary["gemms"] == len(gemms) == 97
    int8_pairs = 0
    for n in gemms:
        w = producer[n.input[1]]
        assert w.op_type == "DequantizeLinear", n.name
        codes, scales = inits.get(w.input[0]), inits.get(w.input[1])
        if codes is not None:  # a weight (not an activation x activation product)
            assert codes.dtype == np.int8 and np.abs(codes.astype(int)).max() <= 127
            axis = next(a.i for a in w.attribute if a.name == "axis")
            assert scales.shape == (codes.shape[axis],)
        a = producer.get(n.input[0])
        original = n.input[0].removesuffix("__dq")
        if TENSORS[original]["dtype"] == "int8":
            assert a is not None and a.op_type == "DequantizeLinear"
            assert producer[a.input[0]].op_type == "QuantizeLinear"
            assert float(inits[a.input[1]]) == pytest.approx(TENSORS[original]["scale"], rel=1e-7)
            int8_pairs += TENSORS[n.input[1].removesuffix("__dq")]["dtype"] == "int8"
        else:  # int16: ORT has no int8 kernel for it; the activation stays float
            assert a is None or a.op_type != "DequantizeLinear"
    assert int8_pairs == summary["int8_x_int8"] > 0


def test_weight_codes_are_the_fixed_models_rounding():
    w = np.array([[0.5, -1.0], [0.25, 1.0], [-0.126, 0.0]], np.float32)
    codes = qdq_export.quantize(w, [1.0 / 127 * 0.5, 1.0 / 127], 1, "int8")
    assert codes.tolist() == [[127, -127], [64, 127], [-32, 0]]  # 63.5 -> 64 (ties to even), clipped
    assert qdq_export.quantize(np.array([1e9], np.float32), [1.0], None, "int16").tolist() == [32767]


def test_float_form_stores_the_dequantized_weights(tmp_path):
    out = tmp_path / "f.onnx"
    summary = qdq_export.export(ONNX, PARAMS, out, "float")
    model = onnx.load(str(out))
    inits = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
    fq = [k for k in inits if k.endswith("__fq")]
    assert len(fq) > 0 and summary["int8_x_int8"] == 34
    name = fq[0].removesuffix("__fq")
    e = TENSORS[name]
    shape = [1] * inits[fq[0]].ndim
    shape[e["axis"]] = -1
    codes = inits[fq[0]] / np.asarray(e["scales"], np.float32).reshape(shape)
    np.testing.assert_allclose(codes, np.rint(codes), atol=1e-3)


def test_parameters_of_another_onnx_are_refused(tmp_path):
    bad = json.loads(PARAMS.read_text())
    bad["onnx_sha256"] = "0" * 64
    (tmp_path / "i2xtraj_rt.onnx").write_bytes(ONNX.read_bytes())
    (tmp_path / "p.json").write_text(json.dumps(bad))
    with pytest.raises(params.ParamsError, match="SHA-256|sha256"):
        qdq_export.export(ONNX, tmp_path / "p.json", tmp_path / "out.onnx")


def test_onnx_runtime_runs_it_within_the_fixed_models_golden_bounds_of_float(tmp_path):
    """The export is the quantization, not something else: ORT on the QDQ file stays within the
    fixed-point golden test's bounds of ORT on the float file (5.6 cm mean position error over the
    present agents, modes in interval order; probabilities 0.05) on two golden scenes, and a wrong
    scale (every activation scale x 8) does not."""
    sys.path.insert(0, str(REPO / "model"))
    from i2xtraj import export, ort

    if not ort.available():
        export.ensure_ort()
    out = tmp_path / "qdq.onnx"
    qdq_export.export(ONNX, PARAMS, out)
    bad = json.loads(PARAMS.read_text())
    for e in bad["tensors"].values():
        if e["kind"] in ("activation", "view") and e.get("dtype") == "int8":
            e["scale"] *= 8
    (tmp_path / "i2xtraj_rt.onnx").write_bytes(ONNX.read_bytes())
    (tmp_path / params.PARAMS_FILE).write_text(json.dumps(bad))
    qdq_export.export(tmp_path / "i2xtraj_rt.onnx", tmp_path / params.PARAMS_FILE, tmp_path / "bad.onnx")

    def errors(path, scene):
        inputs = export.load_golden_inputs(MODEL / "golden" / scene, 256)
        rows = int(inputs["agent_mask"][:, -1].sum())
        ref, got = ort.run(ONNX, inputs), ort.run(path, inputs)
        order = lambda o: o["traj_map"][:rows][:, np.argsort(o["mode_order"])]  # noqa: E731
        probs = lambda o: o["agent_probs"][:rows][:, np.argsort(o["mode_order"])]  # noqa: E731
        return (float(np.linalg.norm(order(got) - order(ref), axis=-1).mean()),
                float(np.abs(probs(got) - probs(ref)).max()))

    for scene in ("scene_00", "scene_01"):
        mean, prob = errors(out, scene)
        print(f"QDQ vs float, {scene}: mean {mean:.4f} m, worst probability {prob:.4f}")
        assert mean <= 0.056 and prob <= 0.05, (scene, mean, prob)
    assert errors(tmp_path / "bad.onnx", "scene_00")[0] > 0.056
