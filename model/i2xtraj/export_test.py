import numpy as np
import onnx
import pytest
import torch

from i2xtraj import data, export, ort
from i2xtraj import preprocess as pp
from i2xtraj.config import Geometry, Sizes
from i2xtraj.model import I2XTrajRT
from i2xtraj.onnx_ops import SUPPORTED_OPS, UnsupportedOpError, check_ops


@pytest.fixture(scope="module")
def exported(tmp_path_factory, sample_train):
    torch.manual_seed(3)
    sizes, geo = Sizes(), Geometry()
    net = I2XTrajRT(sizes, geo).eval()
    smp = sample_train[0]
    frame = pp.build_frame(smp.scene, smp.map_t, sizes, geo, now=smp.now)
    example = data.graph_inputs(frame, smp.map_t.inputs)
    path = tmp_path_factory.mktemp("onnx") / "m.onnx"
    ops = export.export_onnx(net, sizes, example, path)
    return net, example, path, ops


def test_exported_graph_passes_the_checker_with_static_shapes_and_supported_ops(exported):
    _, example, path, ops = exported
    model = onnx.load(str(path))
    onnx.checker.check_model(model, full_check=True)
    assert set(ops) <= SUPPORTED_OPS and "Shape" not in ops
    assert model.opset_import[0].version == 17
    shapes = {v.name: [d.dim_value for d in v.type.tensor_type.shape.dim] for v in model.graph.input}
    assert shapes == {n: list(example[n].shape) for n in pp.GRAPH_INPUTS}


def test_op_check_rejects_an_op_the_generator_lacks(tmp_path):
    class CumSum(torch.nn.Module):
        def forward(self, x):
            return torch.cumsum(x, dim=0)

    path = tmp_path / "cumsum.onnx"
    torch.onnx.export(CumSum(), (torch.ones(4),), str(path), opset_version=17)
    with pytest.raises(UnsupportedOpError, match="CumSum"):
        check_ops(onnx.load(str(path)))


def test_onnx_runtime_matches_torch_on_a_sample_scene(exported):
    if not ort.available():
        export.ensure_ort()
    net, example, path, _ = exported
    got = ort.run(path, example)
    want = export.torch_outputs(net, example)
    n = int(example["agent_mask"][:, -1].sum())
    for name, ref in want.items():
        g = got[name][:n] if name in export.ROW_TENSORS else got[name]
        r = ref[:n] if name in export.ROW_TENSORS else ref
        assert export.parity_excess(g, r) <= 0, name


def test_issue16_model_exports_within_the_generators_ops_and_matches_torch(tmp_path, sample_train):
    """Smooth decoder (a constant basis and a MatMul), per-agent mode order (TopK, GatherElements),
    lane topology slots: the same input and output contract, only supported ops."""
    from i2xtraj.config import Switches
    torch.manual_seed(7)
    sizes, geo = Sizes(n_max=32, basis_degree=6, topology_slots=4), Geometry()
    net = I2XTrajRT(sizes, geo, Switches(sort_modes=True)).eval()
    smp = sample_train[0]
    map_t = pp.build_map(smp.scene, sizes, geo)
    frame = pp.build_frame(smp.scene, map_t, sizes, geo, now=smp.now)
    example = data.graph_inputs(frame, map_t.inputs)
    path = tmp_path / "m16.onnx"
    ops = export.export_onnx(net, sizes, example, path)
    assert set(ops) <= SUPPORTED_OPS and "MatMul" in ops and "TopK" in ops
    if not ort.available():
        export.ensure_ort()
    got, want = ort.run(path, example), export.torch_outputs(net, example)
    n = int(example["agent_mask"][:, -1].sum())
    for name, ref in want.items():
        g = got[name][:n] if name in export.ROW_TENSORS else got[name]
        r = ref[:n] if name in export.ROW_TENSORS else ref
        assert export.parity_excess(g, r) <= 0, name
