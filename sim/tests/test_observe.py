"""Observation mode: noise of the stated size, drop-outs, occlusion by large vehicles."""
import numpy as np
import pytest

from conftest import SAMPLE_DIR
from i2xsim import recording
from i2xsim.observe import ObservationModel, observe, occluded
from i2xsim.scene import AGENT_BUS, AGENT_CAR, STATE_DIM, Scene

DEMO = SAMPLE_DIR / "recordings" / "demo_medium_0_sparse_r0"


def scene_of(agents, types, steps=1):
    """agents: per agent (x, y, heading, length, width), constant over `steps`."""
    n = len(agents)
    states = np.zeros((n, steps, STATE_DIM), dtype=np.float32)
    for a, (x, y, h, length, width) in enumerate(agents):
        states[a, :] = (x, y, h, 0, 0, length, width)
    return Scene("s", "i", "test", 0.1, np.arange(steps) * 0.1, np.arange(n, dtype=np.int64),
                 np.array(types, dtype=np.int8), states, np.ones((n, steps), dtype=bool),
                 np.zeros((0, 2), np.float32), np.zeros(0, np.int8), [],
                 np.zeros((steps, 0, 3), np.int8), np.zeros((steps, 0, 3), np.float32))


def test_a_bus_hides_the_car_behind_it_and_nothing_else():
    # Sensor on the ground at the origin; a bus broadside at x = 10 spans
    # bearings within +-34.4 deg.
    scene = scene_of([(10, 0, np.pi / 2, 12.0, 2.5), (20, 0, 0, 4.6, 1.8), (20, 16, 0, 4.6, 1.8),
                      (5, 0, 0, 4.6, 1.8), (20, -2, 0, 4.6, 1.8)],
                     [AGENT_BUS, AGENT_CAR, AGENT_CAR, AGENT_CAR, AGENT_CAR])
    hidden = occluded(scene, np.zeros(2, dtype=np.float32), sensor_height_m=0.0)[:, 0]
    assert hidden.tolist() == [False, True, False, False, True]


def test_the_shadow_of_a_bus_ends_where_the_sight_line_over_its_roof_comes_down():
    # Sensor 6 m up; bus roof 3.2 m, nearest corner 8.75 m away; a car's top is 1.5 m:
    # hidden out to 8.75 * (6 - 1.5) / (6 - 3.2) = 14.06 m; a pedestrian (1.7 m) to 13.4 m.
    scene = scene_of([(10, 0, np.pi / 2, 12.0, 2.5), (13.5, 0, 0, 4.6, 1.8), (14.5, 0, 0, 4.6, 1.8)],
                     [AGENT_BUS, AGENT_CAR, AGENT_CAR])
    assert occluded(scene, np.zeros(2, np.float32), 6.0)[:, 0].tolist() == [False, True, False]
    # A sensor on the ground (2-D) never sees past the bus.
    assert occluded(scene, np.zeros(2, np.float32), 0.0)[:, 0].tolist() == [False, True, True]


def test_cars_do_not_occlude():
    scene = scene_of([(10, 0, np.pi / 2, 4.6, 1.8), (20, 0, 0, 4.6, 1.8)], [AGENT_CAR, AGENT_CAR])
    assert not occluded(scene, np.zeros(2, dtype=np.float32)).any()


def test_noise_has_the_configured_sigma_and_truth_is_untouched():
    truth = recording.load(DEMO)
    before = truth.states.copy()
    seen = observe(truth, seed=3, model=ObservationModel(dropout_prob=0.0, occlusion=False))
    assert np.array_equal(truth.states, before)
    err = (seen.states - truth.states)[truth.valid]
    assert np.std(err[:, 0]) == pytest.approx(0.2, rel=0.05)
    assert np.std(err[:, 1]) == pytest.approx(0.2, rel=0.05)
    assert 0.02 < np.std(np.angle(np.exp(1j * err[:, 2]))) < 0.08
    assert np.array_equal(seen.valid, truth.valid)


def test_dropouts_remove_a_plausible_share_and_are_deterministic():
    truth = recording.load(DEMO)
    model = ObservationModel(occlusion=False)
    a, b = observe(truth, seed=4, model=model), observe(truth, seed=4, model=model)
    assert np.array_equal(a.states, b.states) and np.array_equal(a.valid, b.valid)
    lost = 1 - a.valid.sum() / truth.valid.sum()
    assert 0.02 < lost < 0.12  # 2 % of steps start a drop-out of 1..5 steps
    assert not (a.valid & ~truth.valid).any()


def test_committed_observed_tracks_load_on_the_truth_grid():
    truth = recording.load(DEMO)
    seen = recording.load(DEMO, observed=True)
    assert np.array_equal(seen.timestamps, truth.timestamps)
    assert 0.8 < seen.valid.sum() / truth.valid.sum() < 0.99
