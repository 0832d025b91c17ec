"""Physics and traffic-rule metrics on hand-made paths whose values are known."""
import math

import numpy as np
import pytest
import torch

from i2xtraj import data, evaluate, losses, physics, synthetic
from i2xtraj import scene_types as st
from i2xtraj.config import Geometry, Sizes
from i2xtraj.losses import DrivableRaster

DT = 0.1
T = np.arange(1, 11) * DT  # 10 steps after now


def test_constant_acceleration_has_that_acceleration_and_no_jerk():
    # x = 0.5 a t^2 with a = 2 m/s^2 from rest at the origin.
    path = np.stack([0.5 * 2.0 * T**2, np.zeros_like(T)], -1)[None, None]
    acc = physics.implied_acceleration(path, np.zeros((1, 2)), DT)
    np.testing.assert_allclose(acc, 2.0, atol=1e-9)
    np.testing.assert_allclose(physics.implied_jerk(path, np.zeros((1, 2)), DT), 0.0, atol=1e-6)


def test_a_zig_zag_has_the_acceleration_of_its_second_differences():
    # y alternates 0, +0.1, 0, +0.1 m ... at 10 Hz: second differences of 0.2 m -> 20 m/s^2.
    y = np.array([0.1 if i % 2 == 0 else 0.0 for i in range(10)])
    path = np.stack([T, y], -1)[None, None]
    acc = physics.implied_acceleration(path, np.zeros((1, 2)), DT)
    # From the present point (0, 0): x grows 0.1 m a step (no x acceleration); y's second differences are 0.2 m.
    np.testing.assert_allclose(acc[0, 0], 20.0, atol=1e-9)
    jerk = physics.implied_jerk(path, np.zeros((1, 2)), DT)
    np.testing.assert_allclose(jerk[0, 0], 400.0, atol=1e-6)  # 0.4 m third differences / 0.001 s^3


def test_accumulator_reports_medians_percentiles_and_the_top_mode():
    smooth = np.stack([T, np.zeros_like(T)], -1)
    zig = np.stack([T, np.array([0.1 if i % 2 == 0 else 0.0 for i in range(10)])], -1)
    paths = np.stack([smooth, zig])[None]  # one agent, two modes
    acc = physics.PhysicsAccumulator()
    acc.add(paths, np.array([[0.2, 0.8]]), np.zeros((1, 2)), DT)
    r = acc.result()
    # Mode 0: 9 steps of ~0 (from the start point: first step (0.1, 0) after (0, 0)), mode 1: 9 steps of 20.
    assert r["top_mode_accel_median"] == pytest.approx(20.0)
    assert r["accel_median"] == pytest.approx(10.0, abs=1e-6)  # median of 9 zeros and 9 twenties
    assert r["accel_p95"] == pytest.approx(20.0)
    assert np.isnan(r["off_drivable_rate"]) and np.isnan(r["red_crossing_rate"])


def _straight_map():
    lane = st.Lane("a", np.stack([np.arange(-50.0, 51.0), np.zeros(101)], 1).astype(np.float32), st.MOVE_STRAIGHT)
    return DrivableRaster.from_map(st.MapData({"a": lane}, np.zeros(2, np.float32), 30.0))


def test_off_drivable_counts_points_beyond_the_widened_lane():
    raster = _straight_map()  # the lane y = 0, widened by 2 m
    path = np.stack([T * 10, np.array([0, 0.5, 1.0, 1.5, 1.9, 2.5, 3, 5, 10, 100.0])], -1)[None, None]
    off = physics.off_drivable(path, raster)
    assert off[0, 0].tolist() == [False] * 5 + [True] * 5  # 100 m is off the grid too


def test_red_crossing_counts_only_a_pass_in_the_heads_direction_during_red():
    stops = physics.StopLines(np.array([[5.0, 0.0]]), np.array([0.0]), np.zeros((10, 1), bool))
    start = np.zeros((1, 2))
    east = np.stack([T * 10, np.zeros_like(T)], -1)  # passes x = 5 between steps 4 and 5 (index 4)
    west = np.stack([10 - T * 10, np.zeros_like(T)], -1)  # from 10 m to 0, against the head's direction
    beside = east + np.array([0.0, 3.0])  # the next lane: 3 m to the side
    paths = np.stack([east, beside])[None]
    assert not physics.red_crossings(paths, start, stops).any()  # green throughout
    stops.red[4:] = True  # red from step index 4 on: the crossing happens at index 4
    assert physics.red_crossings(paths, start, stops).tolist() == [[True, False]]
    assert not physics.red_crossings(west[None, None], np.array([[10.0, 0.0]]), stops).any()
    stops.red[:] = False
    stops.red[5:] = True  # turns red after the path has crossed
    assert not physics.red_crossings(paths, start, stops).any()


def test_modes_crossing_red_count_only_where_the_ground_truth_does_not():
    stops = physics.StopLines(np.array([[5.0, 0.0]]), np.array([0.0]), np.ones((10, 1), bool))
    east = np.stack([T * 10, np.zeros_like(T)], -1)
    stand = np.zeros_like(east)
    paths = np.stack([np.stack([east, stand]), np.stack([east, east])])  # 2 agents, 2 modes
    acc = physics.PhysicsAccumulator()
    acc.add(paths, None, np.zeros((2, 2)), DT, stops=stops, gt_red=np.array([False, True]))
    r = acc.result()
    assert r["red_crossing_rate"] == pytest.approx(3 / 4)
    assert r["red_crossing_rate_gt_clean"] == pytest.approx(1 / 2)  # agent 0 only: one of its two modes


def test_evaluate_reports_physics_for_every_predictor_and_the_ground_truth():
    sizes, geo = Sizes(), Geometry()
    samples = data.make_samples([synthetic.cross_scene(3)], sizes, geo)
    res = evaluate.evaluate_set(samples, evaluate.baseline_predictors(sizes.t_f, geo.dt_s, False), "t",
                                quiet=True, with_physics=True)
    gt = res[evaluate.GROUND_TRUTH]["all"]["physics"]
    cv = res["CV"]["all"]["physics"]
    # The hand-made scene drives at constant velocity: CV and the truth have no acceleration.
    assert gt["accel_p95"] < 1e-2 and cv["accel_p95"] < 1e-2
    assert 0.0 <= cv["off_drivable_rate"] <= 1.0 and cv["red_checked"] > 0


def test_robustness_rows_carry_the_models_physics():
    import torch
    from i2xtraj.model import I2XTrajRT
    sizes, geo = Sizes(basis_degree=6), Geometry()
    torch.manual_seed(0)
    net = I2XTrajRT(sizes, geo).eval()
    samples = data.make_samples([synthetic.cross_scene(5)], sizes, geo)
    out = evaluate.robustness(samples, net, sizes, geo, quiet=True)
    ph = out["history_loss_30"]["model"]["physics"]
    assert ph["accel_p95"] >= ph["accel_median"] >= 0 and ph["red_checked"] > 0
    assert "physics" in out["latency_100ms"]["model"] and "physics" not in out["latency_100ms"]["CV"]


def test_red_line_loss_is_positive_exactly_where_the_metric_counts_a_red_crossing():
    rng = np.random.default_rng(3)
    stops = physics.StopLines(np.array([[5.0, 0.0], [0.0, 6.0]]), np.array([0.0, math.pi / 2]),
                              rng.random((10, 2)) < 0.5)
    paths = rng.normal(0.0, 4.0, (40, 3, 10, 2)).cumsum(axis=2) * 0.5  # random walks through both lines
    start = np.zeros((40, 2))
    want = physics.red_crossings(paths, start, stops)
    got = losses.red_line_overshoot(torch.tensor(paths), torch.tensor(start), torch.tensor(stops.position),
                                    torch.tensor(stops.heading), torch.tensor(stops.red))
    assert want.any() and (~want).any()
    assert ((got > 0).numpy() == want).all()


def test_red_line_loss_pulls_a_path_back_behind_the_red_line_and_spares_a_red_runner():
    stops = physics.StopLines(np.array([[5.0, 0.0]]), np.array([0.0]), np.ones((10, 1), bool))
    east = torch.tensor(np.stack([T * 10, np.zeros_like(T)], -1), dtype=torch.float32)  # through x = 5 on red
    stand = torch.zeros_like(east)
    modes = torch.stack([east, stand])[None].repeat(2, 1, 1, 1).requires_grad_(True)  # 2 agents, 2 modes
    gt = torch.stack([stand, east])  # agent 0 stops at the line, agent 1 ran the red itself
    loss = losses.red_line_loss(modes, gt, torch.zeros(2, 2), torch.zeros(2, dtype=torch.long), [stops])
    # agent 0's crossing mode only: on the line at step index 4, then 1, 2, ..., 5 m past it
    assert float(loss) == pytest.approx((0 + 1 + 2 + 3 + 4 + 5 + 1e-6) / 2, rel=1e-5)
    loss.backward()
    g = modes.grad
    assert (g[0, 0, 5:, 0] > 0).all() and float(g[0, 0, :4].abs().sum()) == 0.0  # descent pulls x back
    assert float(g[0, 1].abs().sum()) == 0.0 and float(g[1].abs().sum()) == 0.0
    assert float(losses.red_line_loss(modes, gt, torch.zeros(2, 2), torch.zeros(2, dtype=torch.long), [None])) == 0.0
