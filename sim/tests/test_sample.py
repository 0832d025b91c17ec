"""Checks the committed sample (sim/sample) against the data contract."""
import copy
import csv
import functools
import json

import numpy as np
import pytest
from matplotlib.path import Path as PolygonPath

from conftest import SAMPLE_DIR
from i2xsim import checks, dataset, mapjson, recording, slicing, v2xseq
from i2xsim.scene import AGENT_PEDESTRIAN, LIGHT_COLOR_NAMES, MOVE_NAMES

RECORDINGS = sorted(p for p in (SAMPLE_DIR / "recordings").iterdir() if p.is_dir())
NAMES = [p.name for p in RECORDINGS]


@functools.lru_cache(maxsize=None)
def load(folder):
    """Loads each recording once per test run (strictly: any bad row fails)."""
    return recording.load(folder, v2xseq.LoadReport(strict=True))


def test_sample_has_every_geometry_and_a_60s_recording():
    meta = [json.loads((p / "meta.json").read_text()) for p in RECORDINGS]
    assert {m["geometry"] for m in meta} == {"large", "medium", "small", "t_junction", "skewed"}
    assert any(m["duration_s"] == 60.0 for m in meta)
    for p in RECORDINGS:
        assert all((p / f).exists() for f in recording.FILES)


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_csv_schemas_and_10hz_grid(folder):
    checks.schema_and_grid(folder, load(folder))


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_remaining_times_count_down_and_roll_over_to_the_next_colour(folder):
    scene = load(folder)
    changes = checks.countdown(folder, scene)
    assert changes > 0 or scene.num_steps < 200


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_can_log_agrees_with_the_light_csv_frame_by_frame(folder):
    checks.can_agrees_with_lights(folder, load(folder))


def test_can_fd_log_of_the_demo_agrees_too():
    folder = SAMPLE_DIR / "recordings" / "demo_medium_0_sparse_r0"
    lines = (folder / "can_fd.log").read_text().splitlines()
    assert lines[1].split()[2].startswith("400##0") and len(lines[1].split("##0")[1]) == 128
    checks.can_agrees_with_lights(folder, load(folder), "can_fd.log")


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_every_vehicle_in_the_intersection_is_within_2m_of_a_lane(folder):
    assert checks.vehicles_on_lanes(folder, load(folder)) > 0


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_map_lanes_are_dense_connected_and_controlled(folder):
    checks.map_is_consistent(folder, load(folder))
    if "large" in folder.name:
        lanes = load(folder).map.lanes.values()
        assert any(MOVE_NAMES[ln.turn_direction] == "UTURN" for ln in lanes)
        assert any(ln.is_intersection and not ln.has_traffic_control for ln in lanes)


def test_checks_catch_a_tampered_light_csv_and_a_vehicle_off_its_lane():
    folder = RECORDINGS[0]
    scene = copy.deepcopy(load(folder))
    scene.light_remaining[5, 0, 0] += 0.1
    with pytest.raises(checks.CheckError, match="count down"):
        checks.countdown(folder, scene)
    with pytest.raises(checks.CheckError, match="remaining"):
        checks.can_agrees_with_lights(folder, scene)
    scene = copy.deepcopy(load(folder))
    polygon = np.asarray(mapjson.load_extra(folder / "map.json")["junction_polygon"])
    a, k = np.argwhere(scene.valid & (scene.agent_types != AGENT_PEDESTRIAN)[:, None])[0]
    scene.states[a, k, :2] = _off_lane_point(scene, polygon)
    with pytest.raises(checks.CheckError, match="from every lane"):
        checks.vehicles_on_lanes(folder, scene)


def _off_lane_point(scene, polygon):
    """A point inside the junction at least 3 m from every lane centerline."""
    pts = np.concatenate([ln.centerline for ln in scene.map.lanes.values()])
    path = PolygonPath(polygon)
    lo, hi = polygon.min(axis=0), polygon.max(axis=0)
    for x in np.linspace(lo[0], hi[0], 60):
        for y in np.linspace(lo[1], hi[1], 60):
            if path.contains_point((x, y)) and np.min(np.linalg.norm(pts - (x, y), axis=1)) > 3:
                return np.array([x, y], dtype=np.float32)
    raise AssertionError("no off-lane point in the junction")


def test_held_out_intersections_never_appear_in_training():
    splits = json.loads((SAMPLE_DIR / "splits.json").read_text())
    held = set(splits["held_out_intersections"])
    site = {p.name: json.loads((p / "meta.json").read_text())["intersection_id"] for p in RECORDINGS}
    for task, parts in splits["tasks"].items():
        assert parts["test"], task
        assert {site[name] for name, _ in parts["test"]} <= held
        for part in ("train", "val", "test_time"):
            assert not {site[name] for name, _ in parts[part]} & held
    # Train, val and test_time windows of one recording never share a step.
    full_cuts = 0
    for task, parts in splits["tasks"].items():
        length = sum(slicing.TASKS[task])
        for name in site:
            spans = [[(s, s + length) for n, s in parts[p] if n == name]
                     for p in ("train", "val", "test_time")]
            present = [sp for sp in spans if sp]
            for earlier, later in zip(present, present[1:]):
                assert max(e for _, e in earlier) <= min(b for b, _ in later), (task, name)
            full_cuts += len(present) == 3
    assert full_cuts > 0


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


@pytest.mark.parametrize("folder", RECORDINGS, ids=NAMES)
def test_slip_roads_are_chained_and_cyclists_keep_to_their_lanes(folder):
    cyclist_states = checks.slip_roads_and_bike_lanes(folder, load(folder))
    meta = json.loads((folder / "meta.json").read_text())
    extra = mapjson.load_extra(folder / "map.json")
    assert bool(extra.get("slip_roads")) == (meta["geometry"] == "large")
    assert bool(extra.get("bicycle_crossings")) == meta.get("bike_lanes", False)


def test_the_check_catches_a_cyclist_in_a_car_lane():
    folder = next(p for p in RECORDINGS if "t_junction" in p.name)
    scene = copy.deepcopy(load(folder))
    from i2xsim.scene import AGENT_BICYCLE
    cyclists = np.flatnonzero(scene.agent_types == AGENT_BICYCLE)
    assert len(cyclists), "the sample's T-junction has no cyclist"
    a = cyclists[0]
    k = np.flatnonzero(scene.valid[a])[0]
    # The innermost car lane of a road, the farthest from its bicycle lane.
    car_lane = next(ln for ln in scene.map.lanes.values() if ln.lane_type == "VEHICLE"
                    and ln.l_neighbor_id is None and not ln.is_intersection)
    scene.states[a, k, :2] = car_lane.centerline[len(car_lane.centerline) // 2]
    with pytest.raises(checks.CheckError, match="from every bicycle lane"):
        checks.slip_roads_and_bike_lanes(folder, scene)
