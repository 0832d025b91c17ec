"""Tests of the calibration (quant/) and of the committed quant_params.json (unit, quant)."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from quant import calibrate, frames, gptq, maps, onnx_exec, params, scheme, simulate  # noqa: E402

from i2xtraj import export, ort  # noqa: E402
from i2xtraj import preprocess as pp  # noqa: E402

MODEL = REPO / "models" / "i2xtraj-rt"
CARD = json.loads((MODEL / "model_card.json").read_text())
ONNX = MODEL / CARD["onnx_file"]
PARAMS = MODEL / params.PARAMS_FILE


@pytest.fixture(scope="module")
def graph():
    return onnx_exec.load(ONNX, CARD["sizes"]["N_max"])


@pytest.fixture(scope="module")
def committed():
    return params.load(PARAMS, ONNX)


@pytest.fixture(scope="module")
def golden():
    return frames.golden_frames(MODEL / CARD["golden"]["folder"])


# ----------------------------------------------------------------------------- the committed file
def test_params_carry_the_onnx_files_sha256(committed):
    assert committed["onnx_sha256"] == params.sha256(ONNX) == CARD["onnx_sha256"]


def test_every_float_tensor_of_the_graph_has_an_entry_with_dtype_and_positive_scales(graph, committed, golden):
    entries = committed["tensors"]
    # Float by what the graph computes (TopK indices, the mode sort's Equal are integer and bool).
    env = simulate.run_float(graph, golden[0])
    float_tensors = set(graph.float_inputs) | {o for n in graph.nodes for o in n.outputs
                                               if env[o].dtype == np.float32}
    assert "mode_order" not in float_tensors
    assert float_tensors - set(entries) == set()
    for name, e in entries.items():
        assert e["dtype"] in ("int8", "int16", "int32", "float"), name
        if e["kind"] in params.SCALED_KINDS:
            scales = e.get("scales", [e.get("scale")])
            assert all(np.isfinite(s) and s > 0 for s in scales), name
        if e["kind"] == "activation":
            assert e["dtype"] in ("int8", "int16") and e["range"] > 0, name
            assert e["range_method"] in ("max", "p99.99", "p99.9", "fixed"), name
            assert e["scale"] == pytest.approx(e["range"] / scheme.QMAX[e["dtype"]], rel=1e-12), name
        if e["kind"] == "weight":
            w = graph.constants[name]
            assert len(e["scales"]) == w.shape[e["axis"]], name
        if e["kind"] == "bias":  # int32 at input scale x weight scale, per channel
            w = entries[e["weight"]]
            root = entries[e["input"]]
            in_scale = root["scale"]
            assert np.allclose(e["scales"], in_scale * np.asarray(w["scales"]), rtol=1e-12), name


def test_views_share_their_roots_codes(committed):
    entries = committed["tensors"]
    for name, e in entries.items():
        if e["kind"] == "view":
            root = entries[e["same_as"]]
            assert root["kind"] == "activation" and (root["dtype"], root["scale"]) == (e["dtype"], e["scale"]), name


def test_fake_quant_model_on_golden_scenes_is_within_the_reports_bound(graph, committed, golden):
    """The file's own scales on the 8 held-out golden scenes: output error within the budget the
    report justifies, and the metrics within the issue's target (2 % relative, MR 1 point)."""
    qg, plan = simulate.from_params(graph, committed)
    errs = []
    for f in golden:
        ref = simulate.run_float(graph, f)
        errs.append(simulate.output_error(ref, simulate.run_quantized(qg, plan, f), f.agents,
                                          scheme.agent_mode_order(graph)))
    err = simulate.mean_error(errs, [f.agents for f in golden])
    budget = committed["calibration"]["budget"]
    assert err["pos_mean_m"] <= budget["pos_mean_m"], err
    assert err["final_mean_m"] <= budget["final_mean_m"], err
    assert err["prob_max"] <= budget["prob_max"], err
    m = calibrate.metric_deltas(graph, scheme.classify(graph, pp.GRAPH_INPUTS_STATIC), plan, golden,
                                qgraph=qg)
    for k in ("minADE", "minFDE", "minJointADE", "minJointFDE"):
        assert abs(m[k]["relative"]) <= 0.02, (k, m[k])
    assert abs(m["MR"]["delta"]) <= 0.01, m["MR"]


def test_report_matches_the_file(committed):
    report = json.loads((MODEL / "quant_report.json").read_text())
    assert report["onnx_sha256"] == committed["onnx_sha256"]
    by_name = {r["tensor"]: r for r in report["tensors"]}
    for name, e in committed["tensors"].items():
        if e["kind"] == "activation":
            assert by_name[name]["dtype"] == e["dtype"] and by_name[name]["range"] == e["range"], name


# ----------------------------------------------------------------------------- rejection
def _write(tmp_path, content) -> Path:
    p = tmp_path / params.PARAMS_FILE
    p.write_text(content if isinstance(content, str) else json.dumps(content))
    return p


def test_a_file_for_another_onnx_is_rejected(tmp_path, committed):
    other = dict(committed, onnx_sha256="0" * 64)
    with pytest.raises(params.ParamsError, match="does not match"):
        params.load(_write(tmp_path, other), ONNX)
    changed = tmp_path / "changed.onnx"
    data = bytearray(ONNX.read_bytes())
    data[-1] ^= 1
    changed.write_bytes(bytes(data))
    with pytest.raises(params.ParamsError, match="calibrate again"):
        params.load(PARAMS, changed)


def test_a_truncated_or_foreign_file_is_rejected(tmp_path, committed):
    with pytest.raises(params.ParamsError, match="cannot read"):
        params.load(_write(tmp_path, PARAMS.read_text()[:1000]), ONNX)
    with pytest.raises(params.ParamsError, match="not a quantization-parameter file"):
        params.load(_write(tmp_path, {"tensors": {}}), ONNX)
    with pytest.raises(params.ParamsError, match="not a quantization-parameter file"):
        params.load(_write(tmp_path, "[1, 2]"), ONNX)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "0.1", None])
def test_a_bad_scale_is_rejected_naming_the_tensor(tmp_path, committed, bad):
    doc = json.loads(json.dumps(committed))
    name = next(n for n, e in doc["tensors"].items() if e["kind"] == "activation")
    doc["tensors"][name]["scale"] = bad
    with pytest.raises(params.ParamsError, match="scale must be a positive"):
        params.load(_write(tmp_path, json.dumps(doc)), ONNX)
    doc = json.loads(json.dumps(committed))
    w = next(n for n, e in doc["tensors"].items() if e["kind"] == "weight")
    doc["tensors"][w]["scales"][3] = bad
    with pytest.raises(params.ParamsError, match=re.escape(w)):
        params.load(_write(tmp_path, json.dumps(doc)), ONNX)


def test_a_tensor_without_dtype_or_with_a_wrong_dtype_is_rejected(tmp_path, committed):
    doc = json.loads(json.dumps(committed))
    name = next(n for n, e in doc["tensors"].items() if e["kind"] == "activation")
    del doc["tensors"][name]["dtype"]
    with pytest.raises(params.ParamsError, match="no kind or dtype"):
        params.load(_write(tmp_path, doc), ONNX)
    doc["tensors"][name]["dtype"] = "int4"
    with pytest.raises(params.ParamsError, match="is not int8 or int16"):
        params.load(_write(tmp_path, doc), ONNX)


# ----------------------------------------------------------------------------- determinism
def _calibrate(out: Path, *extra) -> bytes:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    subprocess.run([sys.executable, "-m", "quant.calibrate", "--model-dir", str(MODEL), "--out-dir", str(out),
                    "--frames", "6", "--sensitivity-frames", "1", "--selection-frames", "2", "--no-report",
                    "--cache-dir", str(REPO / ".cache" / "quant-maps"), *extra], check=True, cwd=REPO, env=env,
                   capture_output=True)
    return (out / params.PARAMS_FILE).read_bytes()


def test_calibrating_twice_writes_the_same_file(tmp_path):
    """A small configuration (6 frames) run twice: byte-identical files that load cleanly."""
    a = _calibrate(tmp_path / "a")
    b = _calibrate(tmp_path / "b")
    assert a == b
    params.load(tmp_path / "a" / params.PARAMS_FILE, ONNX)


# ----------------------------------------------------------------------------- building blocks
def test_fake_quant_is_symmetric_round_to_nearest_and_saturates():
    x = np.array([-1e9, -1.0, -0.0049, 0.0051, 0.5, 1.0, 1e9], np.float32)
    q = scheme.fake_quant(x, 1.0 / 127, "int8")
    codes = np.rint(q * 127).astype(int)
    assert codes.tolist() == [-127, -127, -1, 1, 64, 127, 127]
    assert scheme.fake_quant(np.array([40000.0], np.float32), 1.0, "int16")[0] == 32767
    assert scheme.scale_of(0.0, "int8") == 1.0  # an all-zero tensor keeps code 0 and a valid scale


def test_weight_scales_are_per_output_channel():
    w = np.array([[1.0, -4.0, 0.0], [-2.0, 1.0, 0.0]], np.float32)
    q, s = scheme.quantize_weight(w, 1)
    assert np.allclose(s, [2.0 / 127, 4.0 / 127, 1.0])
    assert np.abs(q - w).max() <= s.max() / 2 + 1e-7


def test_executor_reproduces_the_golden_outputs_at_every_size(graph):
    """The numpy executor is the float reference of the fake-quant runs: torch's golden outputs to
    1e-4, at N_max and re-sized like --dim N_max."""
    for sub in sorted((MODEL / "golden").glob("scene_0[03]")):
        info = json.loads((sub / "info.json").read_text())
        feeds = export.load_golden_inputs(sub, CARD["sizes"]["N_max"])
        ref = ort.read_tensors(sub, "outputs.json")
        for n in (frames.model_size(info["stored_rows"], CARD["sizes"]["N_max"]), CARD["sizes"]["N_max"]):
            f = {k: (v[:n] if k in export.ROW_TENSORS else v) for k, v in feeds.items()}
            out = graph.run(f, rows=n)
            rows = info["stored_rows"]
            for k, v in ref.items():
                got = out[k][:rows] if k in export.ROW_TENSORS else out[k]
                assert np.abs(got.astype(np.float64) - v).max() <= 1e-4, (sub.name, n, k)


def test_rebuilt_map_equals_the_golden_scenes_map():
    """The map stage rebuilt by quant.maps from the sim code equals the exporter's, where the sim
    code has not changed since (small_2)."""
    res = maps.Resolver(REPO / ".cache" / "quant-maps")
    mine = maps.static_inputs(res.map_tensors(maps.WORKTREE, "small_2"))
    sub = next(s for s in sorted((MODEL / "golden").glob("scene_*"))
               if json.loads((s / "info.json").read_text())["intersection_id"] == "small_2")
    from i2xtraj.config import Geometry, Sizes
    ref = pp.build_map(export.read_scene(sub), Sizes(), Geometry()).inputs
    for k in pp.GRAPH_INPUTS_STATIC:
        assert np.array_equal(mine[k], ref[k]), k


def test_a_map_that_does_not_reproduce_the_frames_is_refused():
    """Frames of one intersection checked against another's map: the resolver names the error."""
    res = maps.Resolver(REPO / ".cache" / "quant-maps")
    with pytest.raises(ValueError, match="no sim revision rebuilds the map"):
        res.resolve("small_2", lambda mt: 1.0, 0.02, revisions=[maps.WORKTREE])


def test_classification_marks_the_masks_and_the_fused_accumulators(graph):
    t = scheme.classify(graph, pp.GRAPH_INPUTS_STATIC)
    assert t["agent_mask"].kind == "mask"
    assert t["/net/history_attn/Mul_output_0"].kind == "mask"  # (mask - 1) * 1e9
    assert t["/net/history_attn/Add_3_output_0"].kind == "view"  # score + additive mask: a select
    assert t["/net/history_attn/score/MatMul_output_0"].kind == "activation"  # the softmax input
    assert t["/net/agent_enc/agent_enc.0/MatMul_output_0"].kind == "accumulator"  # before its bias
    assert t["/net/classifier/classifier.0/Add_output_0"].kind == "accumulator"  # fused with its Relu
    assert t["agent_pose"].kind == "boundary" and t["/Slice_1_output_0"].kind == "activation"


def test_the_mode_sort_permutation_is_an_exact_view_and_the_basis_a_weight(graph):
    """Issue 16's graph: the per-agent mode sort's one-hot product picks rows (a view of the modes,
    i2x-codegen's GatherElements), the smooth decoder's constant basis is a weight per row."""
    t = scheme.classify(graph, pp.GRAPH_INPUTS_STATIC)
    order = scheme.agent_mode_order(graph)
    if CARD["switches"].get("sort_modes"):
        assert order is not None
        sorts = [n for n in graph.nodes if n.op == "MatMul" and scheme.is_one_hot(graph, n.inputs[0])]
        assert len(sorts) == 1
        assert t[sorts[0].inputs[0]].kind == "mask"
        assert t[sorts[0].outputs[0]].kind == "view" and t[sorts[0].outputs[0]].source == sorts[0].inputs[1]
        assert not any(n.op == "Equal" and n.outputs[0] in t for n in graph.nodes)
    else:
        assert order is None
    left = [n for n in graph.nodes if n.op == "MatMul" and n.inputs[0] in graph.constants]
    assert len(left) == (1 if CARD["sizes"].get("basis_degree", 0) > 0 else 0)
    for n in left:
        assert t[n.inputs[0]].kind == "weight" and t[n.inputs[0]].axis == 0


def test_promotion_target_is_the_margin_and_lifts_only_the_parts_the_int8_weights_exceed():
    budget = {"pos_mean_m": 0.03, "final_mean_m": 0.06, "prob_max": 0.05}
    m = calibrate.SELECTION_MARGIN
    got = calibrate.promotion_target(budget, {"pos_mean_m": 0.02, "final_mean_m": 0.05, "prob_max": 0.04})
    assert got == pytest.approx({k: m * v for k, v in budget.items()})
    got = calibrate.promotion_target(budget, {"pos_mean_m": 0.02, "final_mean_m": 0.05, "prob_max": 0.08})
    assert got["pos_mean_m"] == pytest.approx(m * 0.03) and got["final_mean_m"] == pytest.approx(m * 0.06)
    assert got["prob_max"] == pytest.approx(0.08 + 0.5 * m * 0.05)


def test_gptq_codes_lower_the_output_error_on_correlated_inputs_and_keep_the_scales():
    """Inputs of very different sizes and correlated (as the agent features are): the codes at the
    same per-column scales give a smaller output error than round-to-nearest, on inputs drawn apart
    from the ones that weighed the rounding; a never-seen input rounds to nearest."""
    rng = np.random.default_rng(3)
    k, n = 14, 32
    mix = rng.normal(size=(k, k)) * np.geomspace(20.0, 0.05, k)[:, None]
    x = rng.normal(size=(4000, k)) @ mix
    x[:, 5] = 0.0  # never seen
    w = rng.normal(size=(k, n)).astype(np.float32) * np.geomspace(0.02, 2.0, k)[:, None].astype(np.float32)
    s = scheme.weight_scales(w, 1)
    codes = gptq.round_rows(w, x[:2000].T @ x[:2000], s)
    assert codes.dtype == np.int8 and np.abs(codes.astype(int)).max() <= 127
    nearest = np.clip(np.rint(w / s), -127, 127)
    assert np.array_equal(codes[5], nearest[5])
    y = x[2000:] @ w
    e_gptq = np.mean((x[2000:] @ (codes * s) - y) ** 2)
    e_near = np.mean((x[2000:] @ (nearest * s) - y) ** 2)
    assert e_gptq < 0.7 * e_near, (e_gptq, e_near)
    q, s2 = scheme.quantize_weight(w, 1, codes)
    assert np.array_equal(s2, s) and np.allclose(q, codes * s, rtol=1e-6)
    with pytest.raises(ValueError, match="shape"):
        scheme.quantize_weight(w, 1, codes[:, :4])


def test_weight_codes_round_trip_and_bad_codes_are_refused():
    codes = np.array([[-127, 0, 5], [127, -1, 2]], np.int8)
    text = params.encode_codes(codes)
    assert np.array_equal(params.decode_codes(text, (2, 3), "w"), codes)
    with pytest.raises(params.ParamsError, match="base64"):
        params.decode_codes("not base64!", (2, 3), "w")
    with pytest.raises(params.ParamsError, match="6 weight codes for a weight of shape"):
        params.decode_codes(text, (3, 3), "w")
    with pytest.raises(params.ParamsError, match="-128"):
        params.decode_codes(params.encode_codes(np.array([-128], np.int8)), None, "w")


def test_the_committed_file_codes_every_matmul_weight_the_generator_reads_by_name(graph):
    """Every MatMul / Gemm right operand has GPTQ codes in the committed file, in its ONNX shape,
    within one step of round-to-nearest where that matters least (a sanity bound, not the method:
    GPTQ may move a code further), and the constant-left basis none (the generator renames it)."""
    committed = params.load(MODEL / params.PARAMS_FILE, ONNX)
    t = scheme.classify(graph, pp.GRAPH_INPUTS_STATIC)
    coded = gptq.coded_weights(graph, t)
    assert coded
    for name in coded:
        e = committed["tensors"][name]
        assert e.get("rounding") == "gptq", name
        c = params.decode_codes(e["codes"], graph.constants[name].shape, name)
        near = scheme.quantize_weight(graph.constants[name], e["axis"])[0]
        s = np.asarray(e["scales"]).reshape([-1 if a == e["axis"] % 2 else 1 for a in range(2)])
        assert np.mean(np.abs(c - np.rint(near / s))) < 1.0, name
    for n in graph.nodes:
        if n.op == "MatMul" and n.inputs[0] in graph.constants:
            assert "codes" not in committed["tensors"][n.inputs[0]]
    # The exporter's copies of one projection, summed: one set of codes (i2x-codegen merges them).
    pairs = gptq.factored_pairs(graph, coded)
    assert pairs  # the temporal attentions project agents and edges by copies of one weight
    for w1, w2, _, _ in pairs:
        assert committed["tensors"][w1]["codes"] == committed["tensors"][w2]["codes"], (w1, w2)
