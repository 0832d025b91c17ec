import math

import numpy as np

from i2xtraj import baselines, data, evaluate, synthetic
from i2xtraj import scene_types as st
from i2xtraj.config import Geometry, Sizes

SIZES, GEO = Sizes(), Geometry()


def test_cv_and_cv_along_the_lane_are_exact_for_constant_speed_on_straight_lanes():
    samples = data.make_samples([synthetic.cross_scene(8)], SIZES, GEO)
    results = evaluate.evaluate_set(samples, {"CV": evaluate.cv_predictor(SIZES.t_f, GEO.dt_s),
                                              "CV-lane": evaluate.lane_predictor(SIZES.t_f, GEO.dt_s)}, "t", quiet=True)
    # The lane follower projects onto float32 polylines: centimetres, not micrometres.
    for name, tolerance in (("CV", 1e-3), ("CV-lane", 0.05)):
        r = results[name]["all"]
        assert r["agents"] > 0 and r["minFDE"] < tolerance and r["MR"] == 0.0, name


def test_cv_along_the_lane_follows_a_curve_that_cv_leaves():
    # A quarter circle of radius 20 m, driven counter-clockwise at 5 m/s from (20, 0).
    ang = np.linspace(0, math.pi / 2, 40)
    arc = np.stack([20 * np.cos(ang), 20 * np.sin(ang)], 1).astype(np.float32)
    straight = np.stack([np.zeros(60), 20 + np.arange(60)], 1).astype(np.float32)
    lanes = {"arc": st.Lane("arc", arc, st.MOVE_LEFT, successors=["up"]),
             "up": st.Lane("up", straight, st.MOVE_STRAIGHT)}
    follower = baselines.LaneFollower(st.MapData(lanes, np.zeros(2, np.float32), 30.0))
    pred = follower.predict(np.array([20.0, 0.0]), math.pi / 2, 5.0, 50, 0.1)
    s = 25.0  # metres travelled in 5 s; the arc is 31.4 m long
    want = np.array([20 * math.cos(s / 20), 20 * math.sin(s / 20)])
    assert np.linalg.norm(pred[-1] - want) < 0.3
    assert np.allclose(np.linalg.norm(pred, axis=1), 20.0, atol=0.3)
    # Off every lane, or against its direction: no lane prediction (CV takes over).
    assert follower.predict(np.array([50.0, 50.0]), 0.0, 5.0, 50, 0.1) is None
    assert follower.predict(np.array([20.0, 0.0]), -math.pi / 2, 5.0, 50, 0.1) is None
