"""Checks the committed sample (sim/sample) against the data contract."""
import csv
import json
from collections import defaultdict

import numpy as np
import pytest
from matplotlib.path import Path as PolygonPath
from scipy.spatial import cKDTree

from conftest import SAMPLE_DIR
from i2xsim import canlog, dataset, dbc, mapjson, recording, v2xseq
from i2xsim.scene import AGENT_PEDESTRIAN, LIGHT_COLOR_NAMES, MOVE_NAMES
from i2xsim.signals import COLOR_OF_EVENT

RECORDINGS = sorted(p for p in (SAMPLE_DIR / "recordings").iterdir() if p.is_dir())
NAMES = [p.name for p in RECORDINGS]


def test_sample_has_every_geometry_and_a_60s_recording():
    meta = [json.loads((p / "meta.json").read_text()) for p in RECORDINGS]
    assert {m["geometry"] for m in meta} == {"large", "medium", "small", "t_junction", "skewed"}
    assert any(m["duration_s"] == 60.0 for m in meta)
    for p in RECORDINGS:
        assert all((p / f).exists() for f in recording.FILES)


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_csv_headers_follow_the_v2x_seq_schemas(folder):
    with open(folder / "tracks.csv") as f:
        assert next(csv.reader(f)) == v2xseq.TRACK_COLUMNS
    with open(folder / "traffic_lights.csv") as f:
        assert next(csv.reader(f)) == v2xseq.LIGHT_COLUMNS


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_loads_without_a_single_rejected_row_on_a_10hz_grid(folder):
    report = v2xseq.LoadReport(strict=True)
    scene = recording.load(folder, report)
    assert report.rows_used == report.rows_read
    assert np.allclose(np.diff(scene.timestamps), 0.1, atol=1e-6)
    with open(folder / "tracks.csv") as f:
        stamps = sorted({round(float(r["timestamp"]) * 10) for r in csv.DictReader(f)})
    assert np.all(np.diff(stamps) == 1)


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_remaining_times_count_down_and_roll_over_to_the_next_colour(folder):
    scene = recording.load(folder)
    colors, remain = scene.light_colors, np.round(scene.light_remaining * 10).astype(int)
    assert scene.light_positions.shape[0] > 0 and np.all(colors > 0)
    changes = 0
    for k in range(1, scene.num_steps):
        same = colors[k, :, 0] == colors[k - 1, :, 0]
        assert np.all(remain[k, same, 0] == remain[k - 1, same, 0] - 1)
        assert np.all(remain[k - 1, ~same, 0] == 1)
        assert np.all(colors[k, ~same, 0] == colors[k - 1, ~same, 1])
        assert np.all(remain[k, ~same, 0] == remain[k - 1, ~same, 1])
        changes += int((~same).sum())
    assert changes > 0 or scene.num_steps < 200


def _head_groups(folder, scene):
    """Signal group of every light head, from the map's connectors."""
    lanes = json.loads((folder / "map.json").read_text())["LANE"]
    groups = []
    for lane_id, direction in zip(scene.light_lane_ids, scene.light_directions):
        found = {e["signal_group"] for e in lanes.values()
                 if e["is_intersection"] and e["predecessors"] == [lane_id]
                 and e["turn_direction"] == MOVE_NAMES[direction]}
        assert len(found) == 1, (lane_id, direction, found)
        groups.append(found.pop())
    return groups


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_can_log_agrees_with_the_light_csv_frame_by_frame(folder):
    scene = recording.load(folder)
    frames = list(canlog.decode(canlog.read(folder / "can.log")))
    beats = [f for f in frames if f["name"] == "CTRL_HEARTBEAT"]
    assert len(beats) == scene.num_steps
    assert np.allclose([b["timestamp"] for b in beats], scene.timestamps, atol=1e-6)
    for a, b in zip(beats, beats[1:]):
        assert b["alive_counter"] == (a["alive_counter"] + 1) % 256
    raw = [fr for fr in canlog.read(folder / "can.log") if fr.frame_id == 767]
    assert all(dbc.crc8_sae_j1850(fr.data[:7]) == fr.data[7] for fr in raw)

    per_step = defaultdict(dict)  # step -> group -> frame
    step = -1
    for f in frames:
        if f["name"] == "CTRL_HEARTBEAT":
            step += 1
        else:
            assert 0 <= f["timestamp"] - scene.timestamps[step] < 0.01
            per_step[step][int(f["group_id"])] = f
    groups = _head_groups(folder, scene)
    n = scene.num_steps
    for h, g in enumerate(groups):
        events = [int(per_step[k][g]["event_state"]) for k in range(n)]
        likely = [round(per_step[k][g]["likely_end"] * 10) for k in range(n)]
        colour = [COLOR_OF_EVENT[e] for e in events]
        assert colour == list(scene.light_colors[:, h, 0])
        for k in range(1, n):
            if events[k] == events[k - 1]:
                assert likely[k] == likely[k - 1] - 1
            else:
                assert likely[k - 1] == 1
        # The CSV's remaining time is the time to the next colour change in the CAN stream.
        remain = np.round(scene.light_remaining[:, h, 0] * 10).astype(int)
        change_at = None
        for k in range(n - 1, -1, -1):
            if k + 1 < n and colour[k + 1] != colour[k]:
                change_at = k + 1
            if change_at is not None:
                assert remain[k] == change_at - k, (h, k)
            else:
                assert remain[k] >= max(likely[k], n - k)
        for k in range(n):
            f = per_step[k][g]
            assert f["min_end"] <= f["likely_end"] <= f["max_end"]


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_every_vehicle_in_the_intersection_is_within_2m_of_a_lane(folder):
    scene = recording.load(folder)
    extra = mapjson.load_extra(folder / "map.json")
    polygon = PolygonPath(np.asarray(extra["junction_polygon"]))
    points = []
    for lane in scene.map.lanes.values():
        c = lane.centerline.astype(float)
        for a, b in zip(c[:-1], c[1:]):
            n = max(int(np.ceil(np.linalg.norm(b - a) / 0.1)), 1)
            points.append(a + (b - a) * np.linspace(0, 1, n + 1)[:, None])
    tree = cKDTree(np.concatenate(points))
    vehicles = scene.agent_types != AGENT_PEDESTRIAN
    xy = scene.states[vehicles][..., :2][scene.valid[vehicles]]
    inside = xy[polygon.contains_points(xy)]
    assert len(inside) > 0
    distance, _ = tree.query(inside)
    assert distance.max() < 2.0


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_map_lanes_are_dense_connected_and_controlled(folder):
    scene = recording.load(folder)
    lanes = scene.map.lanes
    for lane in lanes.values():
        steps = np.linalg.norm(np.diff(lane.centerline, axis=0), axis=1)
        assert steps.max() <= 1.0
        assert all(p in lanes for p in lane.predecessors + lane.successors)
        for nb in (lane.l_neighbor_id, lane.r_neighbor_id):
            assert nb is None or nb in lanes
        if lane.is_intersection and lane.has_traffic_control:
            assert 1 <= lane.signal_group <= 32
    assert scene.map.diameter > 10.0
    if "large" in folder.name:
        assert any(MOVE_NAMES[ln.turn_direction] == "UTURN" for ln in lanes.values())
        assert any(ln.is_intersection and not ln.has_traffic_control for ln in lanes.values())


def test_held_out_intersections_never_appear_in_training():
    splits = json.loads((SAMPLE_DIR / "splits.json").read_text())
    held = set(splits["held_out_intersections"])
    site = {p.name: json.loads((p / "meta.json").read_text())["intersection_id"] for p in RECORDINGS}
    for task, parts in splits["tasks"].items():
        assert parts["test"], task
        assert {site[name] for name, _ in parts["test"]} <= held
        for part in ("train", "val"):
            assert not {site[name] for name, _ in parts[part]} & held
    # Train and val windows of one recording never share a step.
    parts = splits["tasks"]["50+50"]
    for name in {n for n, _ in parts["val"]}:
        last_train_end = max((s + 100 for n, s in parts["train"] if n == name), default=0)
        assert last_train_end <= min(s for n, s in parts["val"] if n == name)


def test_windows_load_as_valid_scenes():
    scenes = list(dataset.load_split(SAMPLE_DIR, "test"))
    assert scenes
    for s in scenes:
        s.validate()
        assert s.num_steps == 100 and s.history_steps == 50
        assert np.all(s.valid[:, 49])


def test_colour_names_written_are_the_schema_names():
    with open(RECORDINGS[0] / "traffic_lights.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["color_1"] for r in rows} <= set(LIGHT_COLOR_NAMES[1:])
