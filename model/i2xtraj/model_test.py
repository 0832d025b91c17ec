import numpy as np
import torch

from i2xtraj import data, losses, preprocess as pp, synthetic
from i2xtraj import scene_types as st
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


ISSUE16 = dict(sizes=Sizes(basis_degree=6, topology_slots=4), switches=Switches(sort_modes=True))


def test_bernstein_basis_sums_to_one_and_reproduces_lines():
    from i2xtraj.model import bernstein_basis
    b = bernstein_basis(5, 50)
    assert b.shape == (50, 6)
    torch.testing.assert_close(b.sum(1), torch.ones(50))
    # Control points i/n on a line give the line itself: sum_i (i/n) b_i(t) = t.
    t = torch.arange(1, 51) / 50.0
    torch.testing.assert_close(b @ (torch.arange(6) / 5.0), t)


def test_smooth_decoder_starts_at_the_present_state_and_is_constant_velocity_at_zero_output(sample_train):
    torch.manual_seed(4)
    sizes, geo = ISSUE16["sizes"], Geometry()
    net = I2XTrajRT(sizes, geo, ISSUE16["switches"]).eval()
    batch = data.collate(sample_train[:2])
    now = batch["agent_feat"][:, -1]
    v0 = now[:, 0:1] * geo.speed_scale_mps * now[:, 1:3]
    with torch.no_grad():
        torch.nn.init.zeros_(net.decoder[-1].weight)
        torch.nn.init.zeros_(net.decoder[-1].bias)
        traj, _ = net(batch)
    steps = torch.arange(1, sizes.t_f + 1)[None, None, :, None] * geo.dt_s
    torch.testing.assert_close(traj, (v0[:, None, None, :] * steps).expand_as(traj))


def test_smooth_decoder_paths_have_bounded_second_differences(sample_train):
    # Whatever the weights, a degree-6 curve over 5 s cannot zig-zag step to step: its second
    # differences are those of a polynomial, far below a points decoder's at the same scale.
    torch.manual_seed(5)
    batch = data.collate(sample_train[:2])
    with torch.no_grad():
        smooth, _ = I2XTrajRT(ISSUE16["sizes"], Geometry()).eval()(batch)
        points, _ = I2XTrajRT(Sizes(), Geometry()).eval()(batch)

    def accel(t):
        return (t[:, :, 2:] - 2 * t[:, :, 1:-1] + t[:, :, :-2]).norm(dim=-1).median() / 0.01

    assert accel(smooth) * 20 < accel(points)


def test_modes_are_ordered_per_agent_by_their_own_score_and_the_loss_finds_each_agents_interval(sample_train):
    torch.manual_seed(6)
    net = I2XTrajRT(ISSUE16["sizes"], Geometry(), ISSUE16["switches"])
    chosen = sample_train[:3]
    batch = data.collate(chosen)
    traj, logits, order = net(batch, with_order=True)
    assert torch.all(logits[:, :-1] >= logits[:, 1:])  # slot 0 is each agent's most likely
    assert torch.all(order.sort(dim=1).values == torch.arange(6))
    assert len({tuple(r) for r in order.tolist()}) > 1  # agents differ in their order
    parts = losses.total_loss(traj, logits, batch, [s.raster for s in chosen], True, order=order)
    parts["loss"].backward()
    # The classifier's output bias shifts every logit alike: softmax cross-entropy is blind to it
    # (its gradient is 0 up to rounding), so it is not asked for here.
    missing = [n for n, p in net.named_parameters()
               if n != "classifier.2.bias" and (p.grad is None or not torch.any(p.grad != 0))]
    assert not missing


def test_lane_topology_slots_hold_predecessor_successor_and_neighbours():
    lanes = {
        "a": st.Lane("a", np.stack([np.arange(0.0, 31.0), np.zeros(31)], 1).astype(np.float32), st.MOVE_STRAIGHT,
                     successors=["b"], l_neighbor_id="c"),
        "b": st.Lane("b", np.stack([np.arange(30.0, 46.0), np.zeros(16)], 1).astype(np.float32), st.MOVE_STRAIGHT,
                     predecessors=["a"]),
        "c": st.Lane("c", np.stack([np.arange(0.0, 31.0), np.full(31, 3.5)], 1).astype(np.float32), st.MOVE_STRAIGHT),
    }
    scene = synthetic.cross_scene(1)
    scene.map = st.MapData(lanes, np.zeros(2, np.float32), 30.0)
    scene.light_lane_ids = ["a"] * len(scene.light_lane_ids)
    sizes = Sizes(topology_slots=4, m_max=8)
    m = pp.build_map(scene, sizes, Geometry())
    # Segments in lane-id order: a0 a1 (15 m each), b0, c0 c1.
    idx, mask = m.inputs["lane_nbr_index"][:5, :4], m.inputs["lane_nbr_mask"][:5, :4]
    assert mask.tolist() == [[0, 1, 1, 0], [1, 1, 1, 0], [1, 0, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0]]
    assert idx[0, 1] == 1 and idx[1, 0] == 0 and idx[1, 1] == 2 and idx[2, 0] == 1  # a0 -> a1 -> b0
    assert idx[0, 2] == 3 and idx[1, 2] == 4  # a's left neighbour c: its nearest piece
    # The other slots are the nearest segments as before.
    assert m.inputs["lane_nbr_mask"][:5, 4:].sum() > 0
