"""Loaders of the real recordings in ${I2X_SHARED_DATA}, and their bad input."""
import numpy as np
import pytest

from conftest import SHARED_DATA
from i2xsim import real, slicing, v2xseq
from i2xsim.scene import (AGENT_PEDESTRIAN, LIGHT_GREEN, LIGHT_RED, LIGHT_UNKNOWN, LIGHT_YELLOW,
                          MOVE_PEDESTRIAN)

SIND = SHARED_DATA / "sind"
VTP = SHARED_DATA / "vtp-tl" / "DJI_0590_0.txt"


@pytest.fixture(scope="module")
def chongqing():
    report = v2xseq.LoadReport()
    return real.load_sind(SIND / "Chongqing" / "6_22_NR_1", report), report


def test_sind_pedestrians_load_at_10hz_with_lights_and_map(chongqing):
    scene, report = chongqing
    assert report.errors == [] and report.rows_used == report.rows_read
    assert scene.num_agents == 40 and np.all(scene.agent_types == AGENT_PEDESTRIAN)
    assert np.allclose(np.diff(scene.timestamps), 0.1001, atol=1e-4)
    # Eight heads: four vehicle lights, four pedestrian lights.
    assert scene.light_colors.shape[1] == 8
    assert (scene.light_directions == MOVE_PEDESTRIAN).sum() == 4
    assert set(np.unique(scene.light_colors[:, :, 0])) <= {LIGHT_RED, LIGHT_GREEN, LIGHT_YELLOW}
    # The map lies over the tracks: most pedestrian positions are within 40 m of its centre.
    xy = scene.states[..., :2][scene.valid]
    assert np.mean(np.linalg.norm(xy - scene.map.center, axis=1) < 40) > 0.9
    assert len(scene.map.lanes) > 20


def test_sind_remaining_time_counts_down_to_the_next_change(chongqing):
    scene, _ = chongqing
    colour, remain = scene.light_colors[:, 0, 0], scene.light_remaining[:, 0, 0]
    known = remain >= 0
    k = np.flatnonzero(known[:-1] & known[1:] & (colour[:-1] == colour[1:]))
    assert len(k) > 1000
    assert np.allclose(remain[k] - remain[k + 1], scene.dt, atol=1e-4)
    changes = np.flatnonzero(colour[1:] != colour[:-1])
    assert len(changes) > 10
    assert np.allclose(remain[changes], scene.dt, atol=1e-4)


def test_sind_windows_for_the_pedestrian_tasks(chongqing):
    scene, _ = chongqing
    for task in ("12+12", "12+18"):
        history, future = slicing.TASKS[task]
        w = next(slicing.windows(scene, history, future, stride=200))
        assert w.num_steps == history + future and w.num_agents > 0


def test_sind_bad_rows_are_reported_and_skipped(tmp_path):
    folder = tmp_path / "rec"
    folder.mkdir()
    head = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,ax,ay"
    rows = ["P1,0,0.0,pedestrian,1.0,2.0,0.5,0.0,0,0",
            "P1,1,100.1,pedestrian,nan,2.0,0.5,0.0,0,0",
            "P1,2,200.2,pedestrian,1.1,2.0,0.5,0.0,0,0",
            "P1,2,200.2,pedestrian,1.1,2.0,0.5,0.0,0,0",
            "P2,0,0.0,alien,1.0,2.0,0.5,0.0,0,0",
            "P3,0,0.0,pedestrian,1.0",
            "P4,3,300.3,pedestrian,5,5,0,0,0,0"]
    (folder / "Ped_smoothed_tracks.csv").write_text("\n".join([head] + rows) + "\n")
    (folder / "Traffic_Lights.csv").write_text(
        "RawFrameID,timestamp(ms),Traffic light 1\n0,-500,0\n3,100.1,7\n6,200.2,1\n6,200.2,1\n")
    report = v2xseq.LoadReport()
    scene = real.load_sind(folder, report)
    assert report.counts == {"non-finite value": 1, "duplicate id in frame": 1, "unknown type": 1,
                             "malformed row": 1, "track lost": 1, "unknown name": 1, "missing map": 1}
    assert scene.map is None
    assert {e.line for e in report.errors if e.cause != "missing map"} == {3, 5, 6, 7}
    assert [e.message for e in report.errors if e.cause == "track lost"] == [
        "every row of track 2 was rejected"]
    assert scene.agent_ids.tolist() == [1, 4]
    assert scene.valid[0].tolist() == [True, False, True, False]
    # Red from before the start, green from frame 2; nothing known after that change.
    assert scene.light_colors[:, 0, 0].tolist() == [LIGHT_RED, LIGHT_RED, LIGHT_GREEN, LIGHT_GREEN]
    assert scene.light_remaining[0, 0, 0] == pytest.approx(2 * real.SIND_DT)
    assert scene.light_remaining[3, 0, 0] == -1 and scene.light_colors[3, 0, 1] == LIGHT_UNKNOWN


def test_sind_without_tracks_or_with_a_missing_column_stops(tmp_path):
    with pytest.raises(v2xseq.LoadError, match="no Ped_smoothed_tracks.csv"):
        real.load_sind(SIND / "Tianjin" / "8_2_1")
    (tmp_path / "Ped_smoothed_tracks.csv").write_text("track_id,frame_id,x,y\nP1,0,1,2\n")
    with pytest.raises(v2xseq.LoadError, match="missing column"):
        real.load_sind(tmp_path)


@pytest.fixture(scope="module")
def vtp():
    report = v2xseq.LoadReport()
    return real.load_vtp_tl(VTP, report), report


def test_vtp_tl_pixel_tracks_with_light_state(vtp):
    scene, report = vtp
    # The recording itself disagrees with itself on a light's state in 5 frames.
    assert report.counts == {"conflicting light state": 5}
    assert all(e.file.endswith("DJI_0590_0.txt") and e.line > 0 for e in report.errors)
    assert scene.units == "px" and scene.num_agents == 85
    assert scene.dt == pytest.approx(1 / 30)
    assert scene.light_colors.shape[1] == 4 and np.all(np.isfinite(scene.light_positions))
    speed = np.hypot(scene.states[..., 3], scene.states[..., 4])[scene.valid]
    assert 0 < np.median(speed) < 500  # px/s
    # Yellow lasts 3 s.
    c = scene.light_colors[:, 0, 0]
    yellow = np.flatnonzero((c[1:] == LIGHT_YELLOW) & (c[:-1] != LIGHT_YELLOW))
    assert len(yellow) >= 1
    k = yellow[0] + 1
    assert scene.light_remaining[k, 0, 0] == pytest.approx(3.0, abs=0.5)


def test_vtp_tl_every_ninth_frame_and_metric_scale():
    scene = real.load_vtp_tl(VTP, metres_per_px=0.05, frame_step=9)
    assert scene.dt == pytest.approx(0.3) and scene.units == "m"
    assert np.allclose(np.diff(scene.timestamps), 0.3)
    xy = scene.states[..., :2][scene.valid]
    assert xy.max() < 0.05 * 2000


def test_vtp_tl_bad_rows(tmp_path):
    rows = ["0\t1\t10\t10\t0\t0\t0\t0\t5",
            "1\t1\t11\t10\t0\t0\t0\t0\t5",
            "1\t1\t11\t10\t0\t0\t0\t0\t5",
            "2\t1\tx\t10\t0\t0\t0\t0\t5",
            "2\t2\t10\t10",
            "3\t1\t13\t10\t0\t0\t0\t7\t5",
            "4\t1\t14\t1e9\t0\t0\t0\t0\t5",
            "5\t1\t15\t10\t0\t0\t0\t2\t0"]
    path = tmp_path / "t.txt"
    path.write_text("\n".join(rows) + "\n")
    report = v2xseq.LoadReport()
    scene = real.load_vtp_tl(path, report)
    assert report.counts == {"duplicate id in frame": 1, "bad number": 1, "malformed row": 1,
                             "unknown name": 1, "absurd value": 1}
    assert [e.line for e in report.errors] == [3, 4, 5, 6, 7]
    assert scene.valid[0].tolist() == [True, True, False, False, False, True]
    assert scene.light_colors[0, 0, 0] == LIGHT_GREEN and scene.light_colors[5, 0, 0] == LIGHT_YELLOW


def test_sind_vehicle_tracks_load_with_their_class_and_size(tmp_path):
    # The public SinD repository keeps vehicle tracks in Git LFS; the loader takes them when present.
    head = ("track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,yaw_rad,heading_rad,length,width,"
            "ax,ay,v_lon,v_lat,a_lon,a_lat")
    rows = ["12,5,500.5,car,1.0,2.0,3.0,0.0,0.1,0.1,4.9,1.9,0,0,3,0,0,0",
            "12,6,600.6,car,1.3,2.0,3.0,0.0,0.1,0.1,4.9,1.9,0,0,3,0,0,0",
            "14,5,500.5,bus,9.0,2.0,0.0,0.0,1.5,1.5,11.8,2.5,0,0,0,0,0,0"]
    (tmp_path / "Veh_smoothed_tracks.csv").write_text("\n".join([head] + rows) + "\n")
    report = v2xseq.LoadReport(strict=True)
    scene = real.load_sind(tmp_path, report, osm_path=SIND / "Chongqing" / "NR_ll2.osm")
    from i2xsim.scene import AGENT_BUS, AGENT_CAR
    assert scene.agent_types.tolist() == [AGENT_CAR, AGENT_BUS]
    assert scene.num_steps == 2 and scene.timestamps[0] == pytest.approx(5 * real.SIND_DT)
    assert scene.states[1, 0, 2] == pytest.approx(1.5) and scene.states[1, 0, 5] == pytest.approx(11.8)


def test_causal_velocity_is_a_backward_difference_that_never_reads_later_frames():
    frames = np.array([0, 1, 2, 4, 5, 6])
    xy = np.array([[0, 0], [1, 0], [3, 0], [7, 0], [8, 2], [9, 2]], float)
    vel = real.causal_velocity(frames, xy, dt=0.5)
    # First row: no earlier position. Frame 4 reaches back over the gap to frame 2.
    np.testing.assert_allclose(vel, [[0, 0], [2, 0], [4, 0], [4, 0], [2, 4], [2, 0]])
    later = xy.copy()
    later[4:] += 100.0
    np.testing.assert_allclose(real.causal_velocity(frames, later, 0.5)[:4], vel[:4])
    # lag 3: frame 6 reaches back to frame 2 (the newest at least 3 frames back).
    np.testing.assert_allclose(real.causal_velocity(frames, xy, 0.5, lag=3)[5], [(9 - 3) / 2, 2 / 2])


def test_causal_headings_hold_while_standing():
    heads = real.causal_headings(np.array([[0, 0], [0, 1.0], [0.01, 0], [-1, 0]]), still=0.05)
    np.testing.assert_allclose(heads, [0, np.pi / 2, np.pi / 2, np.pi])


def test_vtp_tl_velocity_at_now_uses_only_the_past(tmp_path):
    # x grows by 1 px per frame up to frame 20, then by 10: at 30 fps, 30 then 300 px/s.
    rows = []
    x = 0.0
    for f in range(40):
        x += 1.0 if f <= 20 else 10.0
        rows.append(f"{f}\t1\t{x}\t50\t0\t0\t0\t0\t{f / 30:.3f}")
    path = tmp_path / "t.txt"
    path.write_text("\n".join(rows) + "\n")
    scene = real.load_vtp_tl(path, frame_step=9)
    # Scene steps are frames 0, 9, 18, 27, 36; at frame 18 the velocity spans frames 9..18 only.
    assert scene.states[0, 2, 3] == pytest.approx(30.0)
    assert scene.states[0, 1, 3] == pytest.approx(30.0)
    assert scene.states[0, 0, 3] == 0.0  # the first row has no past
    assert scene.states[0, 3, 3] == pytest.approx((7 * 10 + 2 * 1) * 30 / 9)  # frames 19, 20 step 1 px, 21..27 step 10


def test_sind_states_carry_causal_velocity_and_keep_the_recorded_one(tmp_path):
    folder = tmp_path / "city" / "rec"
    folder.mkdir(parents=True)
    head = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,ax,ay"
    rows = [f"P1,{f},{f * 100.1},pedestrian,{0.1 * f * f},0,9.0,0,0,0" for f in range(5)]
    (folder / "Ped_smoothed_tracks.csv").write_text("\n".join([head] + rows) + "\n")
    report = v2xseq.LoadReport()
    scene = real.load_sind(folder, report, osm_path=SIND / "Chongqing" / "NR_ll2.osm")
    assert "missing map" not in report.counts and scene.map is not None
    expected = [0.0] + [(0.1 * f * f - 0.1 * (f - 1) ** 2) / real.SIND_DT for f in range(1, 5)]
    np.testing.assert_allclose(scene.states[0, :, 3], expected, rtol=1e-5)
    np.testing.assert_allclose(scene.recorded_velocity[0, :, 0], 9.0)
    recorded = real.load_sind(folder, osm_path=SIND / "Chongqing" / "NR_ll2.osm", velocity="recorded")
    np.testing.assert_allclose(recorded.states[0, :, 3], 9.0)
    assert recorded.recorded_velocity is None
    # Windows keep the recorded velocity of their own agents and steps.
    w = slicing.window(scene, 1, 2, 2)
    assert w.recorded_velocity.shape == (1, 4, 2)
    with pytest.raises(v2xseq.LoadError, match="velocity"):
        real.load_sind(folder, velocity="central")
    with pytest.raises(v2xseq.LoadError, match="no such map"):
        real.load_sind(folder, osm_path=tmp_path / "nowhere.osm")
    report = v2xseq.LoadReport()
    assert real.load_sind(folder, report).map is None and report.counts == {"missing map": 1}
