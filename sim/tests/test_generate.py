"""Runs SUMO briefly: determinism from the seed, demand levels, agent types."""
import filecmp

import numpy as np
import pytest

from i2xsim import recording, simulate
from i2xsim.intersections import make_intersection
from i2xsim.scene import AGENT_BUS, AGENT_CAR, AGENT_PEDESTRIAN, AGENT_TRUCK


def test_same_seed_gives_byte_identical_recordings(tmp_path):
    inter = make_intersection("t_junction", 0, seed=5)
    for run in ("a", "b"):
        rec = simulate.run(inter, tmp_path / f"work_{run}", "medium", seed=7, duration_s=5.0,
                           warmup_s=30.0)
        recording.write(rec, tmp_path / run)
    for name in recording.FILES:
        assert filecmp.cmp(tmp_path / "a" / name, tmp_path / "b" / name, shallow=False), name


def test_peak_demand_puts_more_than_150_agents_within_100m(tmp_path):
    inter = make_intersection("medium", 0, seed=1)
    rec = simulate.run(inter, tmp_path, "peak",
                       seed=1, duration_s=10.0, warmup_s=150.0)
    sc = rec.scene
    near = ((np.linalg.norm(sc.states[..., :2] - sc.map.center, axis=2) < 100) & sc.valid).sum(0)
    assert near.max() > 150
    types = set(sc.agent_types.tolist())
    assert {AGENT_CAR, AGENT_BUS, AGENT_TRUCK, AGENT_PEDESTRIAN} <= types
    # Sizes are the real ones of each type.
    lengths = {t: float(sc.states[sc.agent_types == t][..., 5].max()) for t in (AGENT_CAR, AGENT_BUS)}
    assert lengths == pytest.approx({AGENT_CAR: 4.6, AGENT_BUS: 12.0})


def test_sparse_demand_is_sparse(tmp_path):
    inter = make_intersection("small", 0, seed=1)
    rec = simulate.run(inter, tmp_path, "sparse",
                       seed=1, duration_s=10.0, warmup_s=60.0)
    near = rec.scene.valid.sum(0)
    assert 0 < near.max() < 40
