"""The demo's acceleration measure (demo_physics.py) on hand-built checkpoints with known behaviour."""
from dataclasses import asdict

import pytest
import torch

from i2xtraj import demo_physics
from i2xtraj.config import Geometry, Sizes, Switches
from i2xtraj.model import I2XTrajRT


def _checkpoint(path, sizes, zero_decoder):
    torch.manual_seed(0)
    net = I2XTrajRT(sizes, Geometry(), Switches())
    if zero_decoder:
        torch.nn.init.zeros_(net.decoder[-1].weight)
        torch.nn.init.zeros_(net.decoder[-1].bias)
    torch.save({"model": net.state_dict(), "sizes": asdict(sizes), "geometry": asdict(Geometry()),
                "switches": asdict(Switches())}, path)
    return path


def test_constant_velocity_paths_have_no_acceleration_and_random_points_have_much(tmp_path):
    smooth = _checkpoint(tmp_path / "s.pt", Sizes(basis_degree=6), zero_decoder=True)
    cv = demo_physics.run(smooth, demo_physics.DEMO, every=300, observed=False)
    assert cv["cycles"] == 2 and cv["agents"] > 0
    assert cv["top_mode_accel_median"] == pytest.approx(0.0, abs=1e-3)  # straight lines at the present velocity
    assert cv["ground_truth_accel_median"] < 1.0  # the simulated tracks drive smoothly
    torch.manual_seed(0)
    points = I2XTrajRT(Sizes(), Geometry()).eval()  # random weights: points that zig-zag
    scene, truth = demo_physics.load(demo_physics.DEMO, observed=False)
    assert demo_physics.measure(points, scene, truth, every=300)["top_mode_accel_median"] > 10.0
