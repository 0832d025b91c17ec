import numpy as np
import torch

from i2xtraj import data, losses, preprocess as pp
from i2xtraj.config import Geometry, Sizes, Switches
from i2xtraj.model import ExportWrapper, I2XTrajRT, parameter_count


def test_forward_and_backward_on_the_committed_sample_reach_every_parameter(sample_train):
    torch.manual_seed(0)
    net = I2XTrajRT(Sizes(), Geometry())
    chosen = sample_train[:3]
    batch = data.collate(chosen)
    traj, logits = net(batch)
    n = batch["agent_feat"].shape[0]
    assert traj.shape == (n, 6, 50, 2) and logits.shape == (n, 6)
    parts = losses.total_loss(traj, logits, batch, [s.raster for s in chosen], dsa=True)
    assert torch.isfinite(parts["loss"])
    parts["loss"].backward()
    missing = [name for name, p in net.named_parameters() if p.grad is None or not torch.any(p.grad != 0)]
    assert not missing
    assert parameter_count(net) < 4_000_000


def test_every_ablation_runs_without_the_parts_it_drops(sample_train):
    batch = data.collate(sample_train[:2])
    for sw in [Switches(csi=False), Switches(map=False), Switches(dsa=False)]:
        net = I2XTrajRT(Sizes(), Geometry(), sw)
        names = [n for n, _ in net.named_parameters()]
        assert sw.csi or not any(n.startswith("light_") for n in names)
        assert sw.map or not any(n.startswith("lane_") for n in names)
        traj, logits = net(batch)
        parts = losses.total_loss(traj, logits, batch, [s.raster for s in sample_train[:2]], sw.dsa)
        parts["loss"].backward()


def test_padding_to_n_max_does_not_change_present_agents(sample_train):
    torch.manual_seed(1)
    sizes, geo = Sizes(), Geometry()
    net = I2XTrajRT(sizes, geo).eval()
    smp = sample_train[0]
    padded = pp.build_frame(smp.scene, smp.map_t, sizes, geo, now=smp.now)
    n = smp.frame["agent_feat"].shape[0]
    with torch.no_grad():
        tight, _ = net({k: torch.from_numpy(v) for k, v in data.graph_inputs(smp.frame, smp.map_t.inputs).items()})
        full, _ = net({k: torch.from_numpy(v) for k, v in data.graph_inputs(padded, smp.map_t.inputs).items()})
    np.testing.assert_allclose(full[:n].numpy(), tight.numpy(), atol=1e-4)


def test_export_wrapper_sorts_scene_modes_and_keeps_them_joint(sample_train):
    torch.manual_seed(2)
    sizes, geo = Sizes(), Geometry()
    net = I2XTrajRT(sizes, geo).eval()
    smp = sample_train[0]
    x = data.graph_inputs(smp.frame, smp.map_t.inputs)
    wrapper = ExportWrapper(net, pp.GRAPH_INPUTS)
    with torch.no_grad():
        world, local, probs, scene_probs, order = wrapper(*[torch.from_numpy(x[n]) for n in pp.GRAPH_INPUTS])
        raw, logits = net({k: torch.from_numpy(v) for k, v in x.items()})
    assert torch.all(scene_probs[:-1] >= scene_probs[1:])
    assert sorted(order.tolist()) == list(range(sizes.k))
    torch.testing.assert_close(local, raw[:, order])  # one order for every agent
    torch.testing.assert_close(probs, torch.softmax(logits, -1)[:, order])
    assert abs(float(scene_probs.sum()) - 1.0) < 1e-5
    pose = x["agent_pose"]
    expect_x = pose[:, 0, None, None] + pose[:, 2, None, None] * local[..., 0].numpy() - pose[:, 3, None, None] * local[..., 1].numpy()
    np.testing.assert_allclose(world[..., 0].numpy(), expect_x, atol=1e-4)
