import numpy as np
import pytest

from i2xtraj import metrics

# Two agents, two modes, two steps; errors worked out by hand in the comments.
GT = np.array([[[1, 0], [2, 0]], [[0, 1], [0, 2]]], float)
PRED = np.array([
    [[[1, 0], [2, 0]], [[1, 1], [2, 3]]],  # agent 0: mode 0 exact; mode 1 errors 1, 3
    [[[0, 1], [0, 5]], [[1, 1], [1, 2]]],  # agent 1: mode 0 errors 0, 3; mode 1 errors 1, 1
], float)


def test_displacement_per_mode():
    ade, fde = metrics.displacement(PRED, GT)
    np.testing.assert_allclose(ade, [[0, 2], [1.5, 1]])
    np.testing.assert_allclose(fde, [[0, 3], [3, 1]])


def test_marginal_picks_mode_by_final_error():
    ade, fde = metrics.displacement(PRED, GT)
    m = metrics.marginal(ade, fde)
    np.testing.assert_allclose(m["minFDE"], [0, 1])
    np.testing.assert_allclose(m["minADE"], [0, 1])  # agent 1: mode 1 (FDE 1), not mode 0's smaller step error
    np.testing.assert_allclose(m["MR"], [0, 0])


def test_joint_uses_one_mode_for_all_agents():
    ade, fde = metrics.displacement(PRED, GT)
    j = metrics.joint(ade, fde)
    # Mean FDE: mode 0 (0 + 3) / 2 = 1.5 beats mode 1 (3 + 1) / 2 = 2.
    assert j["minJointFDE"] == pytest.approx(1.5)
    assert j["minJointADE"] == pytest.approx(0.75)
    assert j["minJointMR_any_agent"] == 1.0  # agent 1 misses by 3 m in mode 0
    assert j["minJointMR"] == 0.0  # the paper's: the scene's minJointFDE 1.5 m is within 2 m


def test_paper_joint_miss_is_the_scene_mean_over_2_m():
    # One mode; final errors 1.5 and 2.7 m: mean 2.1 m > 2 m, a miss in both variants.
    gt = np.zeros((2, 1, 2))
    pred = np.array([[[[1.5, 0]]], [[[0, 2.7]]]])
    j = metrics.joint(*metrics.displacement(pred, gt))
    assert j["minJointFDE"] == pytest.approx(2.1)
    assert j["minJointMR"] == 1.0 and j["minJointMR_any_agent"] == 1.0
    # Errors 0.5 and 2.7 m: mean 1.6 m, the paper's scene is hit, the any-agent variant misses.
    pred[0, 0, 0] = [0.5, 0]
    j = metrics.joint(*metrics.displacement(pred, gt))
    assert j["minJointMR"] == 0.0 and j["minJointMR_any_agent"] == 1.0


def test_accumulator_scores_only_marked_agents_and_masks_steps():
    acc = metrics.Accumulator()
    acc.add_scene(PRED, GT, np.array([True, False]))
    r = acc.result()
    assert (r["agents"], r["scenes"]) == (1, 1)
    assert r["minFDE"] == 0.0 and r["minJointFDE"] == 0.0
    # With the last step masked, FDE is read at step 0.
    ade, fde = metrics.displacement(PRED, GT, np.array([[1, 0], [1, 0]]))
    np.testing.assert_allclose(fde, [[0, 1], [0, 1]])
    np.testing.assert_allclose(ade, [[0, 1], [0, 1]])


def test_single_mode_baseline_gives_equal_marginal_and_joint():
    acc = metrics.Accumulator()
    acc.add_scene(PRED[:, :1], GT, np.array([True, True]))
    r = acc.result()
    assert r["minFDE"] == pytest.approx(1.5) and r["minJointFDE"] == pytest.approx(1.5)
    assert r["MR"] == pytest.approx(0.5)
