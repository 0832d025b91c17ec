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
    original_gemms = [n for n in onnx.load(str(ONNX)).graph.node if n.op_type in ("MatMul", "Gemm")]
    assert summary["gemms"] == len(gemms) == len(original_gemms) >= 97
    int8_pairs = 0
    int8_gemm_inputs = 0  # GEMMs whose activation the file makes int8 (ORT's int8 kernels)
    for n in gemms:
        left = TENSORS[n.input[0].removesuffix("__dq").removesuffix("__fq")]
        if left["kind"] == "mask":  # the mode sort's one-hot product: an exact row pick, kept float
            assert producer.get(n.input[1]) is None or producer[n.input[1]].op_type != "DequantizeLinear"
            continue
        if left["kind"] == "weight":  # the decoder's constant basis on the left: int8 per row
            w = producer[n.input[0]]
            assert w.op_type == "DequantizeLinear", n.name
            codes, scales = inits[w.input[0]], inits[w.input[1]]
            assert codes.dtype == np.int8 and scales.shape == (codes.shape[0],)
            assert next(a.i for a in w.attribute if a.name == "axis") == 0
            continue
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
            int8_gemm_inputs += 1
            assert a is not None and a.op_type == "DequantizeLinear"
            assert producer[a.input[0]].op_type == "QuantizeLinear"
            assert float(inits[a.input[1]]) == pytest.approx(TENSORS[original]["scale"], rel=1e-7)
            int8_pairs += TENSORS[n.input[1].removesuffix("__dq")]["dtype"] == "int8"
        else:  # int16: ORT has no int8 kernel for it; the activation stays float
            assert a is None or a.op_type != "DequantizeLinear"
    # Every int8 x int8 product is counted; there is one wherever the calibration left a GEMM's
    # activation int8 (a calibration that had to make every activation int16 leaves none).
    assert int8_pairs == summary["int8_x_int8"]
    assert (int8_pairs > 0) == (int8_gemm_inputs > 0)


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
    # int8 x int8: a GEMM reading an int8 activation (the file's) and an int8 weight (34 for the
    # issue-19 model; none when the calibration made every activation int16).
    pairs = sum(1 for n in onnx.load(str(ONNX)).graph.node if n.op_type in ("MatMul", "Gemm")
                and TENSORS.get(n.input[0], {}).get("kind") in ("activation", "view")
                and TENSORS[n.input[0]]["dtype"] == "int8" and TENSORS.get(n.input[1], {}).get("kind") == "weight")
    assert len(fq) > 0 and summary["int8_x_int8"] == pairs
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
    scale (every int8 activation's and every weight's scale x 8) does not."""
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
        if e["kind"] == "weight":
            e["scales"] = [v * 8 for v in e["scales"]]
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
