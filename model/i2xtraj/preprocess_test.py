import math
from dataclasses import replace

import numpy as np
import pytest

from i2xtraj import data, preprocess as pp, scene_types as st, synthetic
from i2xtraj.config import Geometry, Sizes

GEO = Geometry()
SIZES = Sizes()


def test_polar_edge_of_a_key_straight_ahead():
    # Query at (1, 1) facing +y; key 10 m further along +y, facing -x.
    e = pp.polar_edges([1, 1], math.pi / 2, [1, 11], math.pi, -0.5, GEO)
    np.testing.assert_allclose(e, [10 / GEO.dist_scale_m, 1, 0, 0, 1, -0.5], atol=1e-6)


def test_polar_edge_of_a_key_on_the_left_and_of_itself():
    e = pp.polar_edges([0, 0], 0.0, [0, 5], 0.0, 0.0, GEO)
    np.testing.assert_allclose(e, [0.5, 0, 1, 1, 0, 0], atol=1e-6)
    same = pp.polar_edges([3, 4], 1.0, [3, 4], 1.0, 0.0, GEO)
    np.testing.assert_allclose(same, [0, 1, 0, 1, 0, 0], atol=1e-6)


def test_nearest_k_breaks_ties_by_lower_index_and_masks_the_rest():
    dist = np.array([[3.0, 1.0, 1.0, 2.0], [5.0, 5.0, 5.0, 5.0]], np.float32)
    cand = np.array([[True, True, True, True], [False, True, False, False]])
    idx, mask = pp.nearest_k(dist, cand, 3)
    np.testing.assert_array_equal(idx, [[1, 2, 3], [1, 0, 0]])
    np.testing.assert_array_equal(mask, [[1, 1, 1], [1, 0, 0]])


def test_light_times_from_current_and_next_colours():
    colors = np.array([[st.LIGHT_GREEN, st.LIGHT_YELLOW, st.LIGHT_RED],
                       [st.LIGHT_RED, st.LIGHT_GREEN, st.LIGHT_YELLOW],
                       [st.LIGHT_UNKNOWN, st.LIGHT_UNKNOWN, st.LIGHT_UNKNOWN]], np.int8)
    remaining = np.array([[4, 3, 30], [10, 20, 3], [0, 0, 0]], np.float32)
    t, mask = pp.light_times(colors, remaining, GEO)
    np.testing.assert_allclose(t[0], [7, -4, 4])  # red after green (4) + yellow (3)
    np.testing.assert_allclose(t[1], [-10, 10, 30])
    np.testing.assert_allclose(t[2], [0, 0, 0])
    np.testing.assert_array_equal(mask, [1, 1, 0])


def test_more_agents_than_n_max_keeps_the_nearest_to_the_centre_and_counts_the_cut():
    scene = synthetic.cross_scene(3)
    now = scene.history_steps - 1
    map_t = pp.build_map(scene, SIZES, GEO)
    frame = pp.build_frame(scene, map_t, SIZES, GEO, n_max=5)
    present = np.flatnonzero(scene.valid[:, now])
    assert int(frame["meta_agents_cut"]) == present.size - 5
    d = np.linalg.norm(scene.states[present, now, :2], axis=1)
    nearest = set(scene.agent_ids[present[np.argsort(d)[:5]]].tolist())
    kept = frame["meta_agent_ids"].tolist()
    assert set(kept) == nearest and kept == sorted(kept)  # rows sorted by track id


def test_padding_rows_are_zero_and_repeated_runs_are_identical():
    scene = synthetic.cross_scene(4)
    map_t = pp.build_map(scene, SIZES, GEO)
    a = pp.build_frame(scene, map_t, SIZES, GEO)
    b = pp.build_frame(scene, pp.build_map(scene, SIZES, GEO), SIZES, GEO)
    n = int(a["meta_exists"].sum())
    for name in pp.GRAPH_INPUTS_FRAME:
        np.testing.assert_array_equal(a[name], b[name])
        assert a[name].dtype in (np.float32, np.int64)
        if a[name].shape[:1] == (SIZES.n_max,):
            assert not a[name][n:].any(), name


def _moved(scene: st.Scene, angle: float, shift) -> st.Scene:
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]], np.float32)
    states = scene.states.copy()
    states[..., :2] = states[..., :2] @ rot.T + np.asarray(shift, np.float32)
    states[..., st.STATE_VX:st.STATE_VY + 1] = states[..., st.STATE_VX:st.STATE_VY + 1] @ rot.T
    states[..., st.STATE_HEADING] += angle
    lanes = {k: replace(l, centerline=(l.centerline @ rot.T + shift).astype(np.float32)) for k, l in scene.map.lanes.items()}
    m = st.MapData(lanes, (scene.map.center @ rot.T + shift).astype(np.float32), scene.map.diameter)
    return replace(scene, states=states, map=m, light_positions=(scene.light_positions @ rot.T + shift).astype(np.float32))


def test_inputs_do_not_depend_on_the_map_frame():
    """QCNet's encoding: rotating and shifting the whole scene changes only agent_pose."""
    scene = synthetic.cross_scene(5)
    moved = _moved(scene, 0.7, [120.0, -35.0])
    fa = pp.build_frame(scene, pp.build_map(scene, SIZES, GEO), SIZES, GEO)
    fb = pp.build_frame(moved, pp.build_map(moved, SIZES, GEO), SIZES, GEO)
    for name in ["agent_feat", "agent_mask", "hist_edge", "agent_nbr_edge", "light_edge", "light_time"]:
        np.testing.assert_allclose(fa[name], fb[name], atol=2e-4, err_msg=name)
    np.testing.assert_array_equal(fa["agent_nbr_index"], fb["agent_nbr_index"])
    np.testing.assert_allclose(np.sort(fa["lane_edge"][..., 0], axis=1), np.sort(fb["lane_edge"][..., 0], axis=1),
                               atol=2e-4)
    assert not np.allclose(fa["agent_pose"], fb["agent_pose"])


def test_a_bad_scene_is_reported_with_its_id():
    scene = synthetic.cross_scene(6, scene_id="broken-scene-17")
    scene.states[0, scene.history_steps - 1, 0] = np.nan
    with pytest.raises(ValueError, match="broken-scene-17"):
        data.make_samples([scene], SIZES, GEO)


def test_map_stage_keeps_the_segments_nearest_the_centre():
    scene = synthetic.cross_scene(7)
    full = pp.build_map(scene, SIZES, GEO)
    small = pp.build_map(scene, SIZES.replace(m_max=10), GEO)
    assert small.segment_count == 10 and small.counts["segments_cut"] == full.segment_count - 10
    d_small = np.linalg.norm(small.segment_center[:10], axis=1).max()
    d_full = np.sort(np.linalg.norm(full.segment_center[: full.segment_count], axis=1))
    assert d_small <= d_full[9] + 1e-4


def test_a_head_of_unknown_position_is_masked_and_no_nan_leaks():
    scene = synthetic.cross_scene(9)
    scene.light_positions[1] = np.nan  # real recordings (SinD) do not say where heads are
    map_t = pp.build_map(scene, SIZES, GEO)
    frame = pp.build_frame(scene, map_t, SIZES, GEO)
    assert frame["light_mask"][1] == 0 and frame["light_mask"][0] == 1
    assert not frame["light_time"][1].any() and not frame["light_edge"][:, 1].any()
    for name in pp.GRAPH_INPUTS_FRAME:
        assert np.isfinite(frame[name]).all(), name


def test_a_scene_without_a_map_gets_no_lane_inputs():
    scene = replace(synthetic.cross_scene(10), map=None)
    map_t = pp.build_map(scene, SIZES, GEO)
    frame = pp.build_frame(scene, map_t, SIZES, GEO)
    assert map_t.segment_count == 0 and not frame["lane_edge_mask"].any()
