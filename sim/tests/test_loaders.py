"""Bad input to the V2X-Seq loaders: each case is reported as file:line with its
cause, the row is skipped, and its good neighbours survive."""
import json

import numpy as np
import pytest

from i2xsim import mapjson, v2xseq
from i2xsim.scene import AGENT_BUS, AGENT_CAR, AGENT_PEDESTRIAN, LIGHT_GREEN, LIGHT_UNKNOWN

HEADER = ",".join(v2xseq.TRACK_COLUMNS)


def row(ts, tid, x=1.0, y=2.0, typ="VEHICLE", sub="CAR", length="4.5"):
    return f"SUMO,{ts},{tid},{typ},{sub},OTHERS,{x},{y},0,{length},1.8,1.5,0.1,1.0,0.0,i1"


def write(tmp_path, rows, header=HEADER, name="tracks.csv"):
    path = tmp_path / name
    path.write_text("\n".join([header] + rows) + "\n")
    return path


def load(path, **kw):
    report = v2xseq.LoadReport(**kw)
    scene = v2xseq.load_scene(path, report=report)
    return scene, report


def test_clean_file_loads_on_the_grid(tmp_path):
    scene, report = load(write(tmp_path, [row(10.0, 1), row(10.1, 1), row(10.1, 2), row(10.2, 2)]))
    assert report.errors == [] and report.rows_used == 4
    assert scene.num_agents == 2 and scene.num_steps == 3
    assert scene.valid.tolist() == [[True, True, False], [False, True, True]]
    assert scene.states[0, 1, 0] == pytest.approx(1.0)


@pytest.mark.parametrize("bad,cause", [
    ("SUMO,10.1,1,VEHICLE", "malformed row"),
    (row(10.1, 1, x="abc"), "bad number"),
    (row(10.1, 1, x="nan"), "non-finite value"),
    (row(10.1, 1, y="1e9"), "absurd value"),
    (row(10.1, 1, length="0"), "absurd value"),
    (row(10.1, 1, typ="UFO", sub="SAUCER"), "unknown type"),
    (row(10.15, 1), "off-grid timestamp"),
])
def test_bad_row_is_skipped_reported_and_neighbours_kept(tmp_path, bad, cause):
    path = write(tmp_path, [row(10.0, 1), bad, row(10.2, 1), row(10.1, 2)])
    scene, report = load(path)
    assert report.counts == {cause: 1}
    err = report.errors[0]
    assert (err.file, err.line, err.cause) == (str(path), 3, cause)
    assert str(err).startswith(f"{path}:3: {cause}")
    assert scene.num_agents == 2
    assert scene.valid[0].tolist() == [True, False, True]


def test_duplicate_id_in_one_frame_keeps_the_first(tmp_path):
    scene, report = load(write(tmp_path, [row(10.0, 1, x=1.0), row(10.0, 1, x=5.0), row(10.1, 1)]))
    assert report.counts == {"duplicate id in frame": 1} and report.errors[0].line == 3
    assert scene.states[0, 0, 0] == pytest.approx(1.0)


def test_non_monotonic_timestamp_is_skipped(tmp_path):
    scene, report = load(write(tmp_path, [row(10.0, 1), row(10.2, 1), row(10.1, 1), row(10.3, 1)]))
    assert report.counts == {"non-monotonic timestamp": 1} and report.errors[0].line == 4
    assert scene.valid[0].tolist() == [True, False, True, True]


def test_a_track_whose_rows_all_fail_is_reported_not_silently_dropped(tmp_path):
    _, report = load(write(tmp_path, [row(10.0, 1), row(10.0, 7, x="nan"), row(10.1, 7, x="inf")]))
    assert report.counts["track lost"] == 1
    lost = [e for e in report.errors if e.cause == "track lost"][0]
    assert "track 7" in lost.message and lost.line == 3


def test_missing_column_stops_with_its_name(tmp_path):
    header = HEADER.replace(",theta", "")
    with pytest.raises(v2xseq.LoadError, match=r"tracks.csv:1: missing column\(s\) theta"):
        load(write(tmp_path, [row(10.0, 1)], header=header))


def test_empty_file_and_all_bad_file_stop(tmp_path):
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(v2xseq.LoadError, match="empty file"):
        load(tmp_path / "empty.csv")
    with pytest.raises(v2xseq.LoadError, match="no usable track row"):
        load(write(tmp_path, [row(10.0, 1, x="nan")]))


def test_strict_mode_stops_at_the_first_bad_row(tmp_path):
    with pytest.raises(v2xseq.LoadError, match=":3: bad number"):
        load(write(tmp_path, [row(10.0, 1), row(10.1, 1, x="?")]), strict=True)


def test_v2x_seq_type_names_and_sub_types_map_to_our_types(tmp_path):
    scene, report = load(write(tmp_path, [row(10.0, 1, sub="VAN"), row(10.0, 2, sub="BUS"),
                                          row(10.0, 3, typ="PEDESTRIAN", sub="")]))
    assert report.errors == []
    assert scene.agent_types.tolist() == [AGENT_CAR, AGENT_BUS, AGENT_PEDESTRIAN]


LIGHT_HEADER = ",".join(v2xseq.LIGHT_COLUMNS)


def light(ts, c1="GREEN", r1="5.0", lane="l1", direction="STRAIGHT"):
    return f"SUMO,{ts},1.0,2.0,{direction},{lane},{c1},{r1},YELLOW,3.0,RED,40.0,i1"


def test_light_rows_load_and_bad_ones_are_skipped(tmp_path):
    tracks = write(tmp_path, [row(10.0, 1), row(10.1, 1), row(10.2, 1)])
    lights = write(tmp_path, [light(10.0), light(10.1, c1="PURPLE"), light(10.1, r1="-1"),
                              light(10.2, r1="4.8"), light(10.2, r1="4.8"),
                              light(10.2, lane="l2", direction="LEFT")],
                   header=LIGHT_HEADER, name="lights.csv")
    report = v2xseq.LoadReport()
    scene = v2xseq.load_scene(tracks, lights, report=report)
    assert report.counts == {"unknown name": 1, "absurd value": 1, "duplicate id in frame": 1}
    assert [e.line for e in report.errors] == [3, 4, 6]
    assert scene.light_colors.shape == (3, 2, 3)
    assert scene.light_colors[:, 0, 0].tolist() == [LIGHT_GREEN, LIGHT_UNKNOWN, LIGHT_GREEN]
    assert scene.light_remaining[2, 0, 0] == pytest.approx(4.8)


def test_map_takes_v2x_seq_string_centerlines_and_rejects_broken_lanes(tmp_path):
    doc = {"LANE": {"7": {"centerline": "['(0.0, 0.0)', '(1.0, 0.0)', '(2.0, 0.5)']",
                          "turn_direction": "LEFT", "is_intersection": True,
                          "has_traffic_control": True, "predecessors": [], "successors": [],
                          "l_neighbor_id": None, "r_neighbor_id": None}}}
    (tmp_path / "map.json").write_text(json.dumps(doc))
    m = mapjson.load(tmp_path / "map.json")
    assert np.allclose(m.lanes["7"].centerline[-1], [2.0, 0.5]) and m.diameter > 0
    doc["LANE"]["7"]["centerline"] = [[0, 0], [float("nan"), 1]]
    (tmp_path / "map.json").write_text(json.dumps(doc))
    with pytest.raises(v2xseq.LoadError, match="lane 7: centerline"):
        mapjson.load(tmp_path / "map.json")
    (tmp_path / "map.json").write_text("{broken")
    with pytest.raises(v2xseq.LoadError, match="not JSON"):
        mapjson.load(tmp_path / "map.json")


@pytest.mark.parametrize("key,value", [("successors", 5), ("predecessors", "8"), ("successors", [[1]]),
                                       ("l_neighbor_id", [3]), ("r_neighbor_id", True)])
def test_a_malformed_lane_relation_is_refused_naming_the_lane_and_field(tmp_path, key, value):
    doc = {"LANE": {"7": {"centerline": [[0, 0], [1, 0]], "successors": [8], "l_neighbor_id": 9}}}
    m_path = tmp_path / "map.json"
    m_path.write_text(json.dumps(doc))
    assert mapjson.load(m_path).lanes["7"].successors == ["8"]
    doc["LANE"]["7"][key] = value
    m_path.write_text(json.dumps(doc))
    with pytest.raises(v2xseq.LoadError, match=f"lane 7: {key} must be"):
        mapjson.load(m_path)
    doc["LANE"]["7"] = [1, 2]
    m_path.write_text(json.dumps(doc))
    with pytest.raises(v2xseq.LoadError, match="lane 7: not an object"):
        mapjson.load(m_path)
