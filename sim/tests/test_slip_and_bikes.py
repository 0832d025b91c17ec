"""The large junction's slip roads and the bicycle lanes: the map JSON says what
they are, SUMO's network gives them their own control, and in a short run
right-turning drivers take the slip roads and cyclists keep to their lanes."""
import json

import numpy as np
import pytest
from matplotlib.path import Path as PolygonPath

from i2xsim import canlog, mapjson, network, recording, simulate
from i2xsim.intersections import (BIKE_GROUP_BASE, SPLIT_M, has_slip, make_intersection,
                                  right_target)
from i2xsim.scene import MOVE_NAMES, MOVE_RIGHT
from i2xsim.signals import SignalSchedule


def _map(inter, tmp_path):
    net = network.read_net(network.build_net(inter, tmp_path))
    links = network.signal_links(inter, net)
    map_data, extra = network.build_map(inter, net, links)
    mapjson.write(map_data, tmp_path / "map.json", inter.intersection_id, extra)
    doc = json.loads((tmp_path / "map.json").read_text())
    return net, links, doc


@pytest.fixture(scope="module")
def large(tmp_path_factory):
    inter = make_intersection("large", 0, seed=1)
    return (inter,) + _map(inter, tmp_path_factory.mktemp("large"))


def test_every_large_arm_has_a_slip_road_of_its_own_in_the_map(large):
    inter, net, _, doc = large
    lanes, extra = doc["LANE"], doc["INTERSECTION"]
    specs = {s.edge_id: s for s in network.edge_specs(inter)}
    polygon = PolygonPath(np.asarray(extra["junction_polygon"]))
    assert len(extra["slip_roads"]) == len(inter.arms)
    for i in range(len(inter.arms)):
        assert has_slip(inter, i)
        r = right_target(inter, i)
        far_kerb = specs[network.far_edge(i)].car_lane(0)
        slip = specs[network.slip_edge(i)].car_lane(0)
        exit_kerb = specs[network.exit_edge(r)].car_lane(0)
        split, merge = f"{far_kerb}>{slip}", f"{slip}>{exit_kerb}"
        # far kerb lane -> split connector -> slip road -> merge connector -> exit
        assert split in lanes[far_kerb]["successors"]
        assert lanes[split]["predecessors"] == [far_kerb] and lanes[split]["successors"] == [slip]
        assert lanes[slip]["predecessors"] == [split] and lanes[slip]["successors"] == [merge]
        assert lanes[merge]["successors"] == [exit_kerb] and merge in lanes[exit_kerb]["predecessors"]
        for lid in (split, slip, merge):
            assert lanes[lid]["turn_direction"] == "RIGHT" and lanes[lid]["is_intersection"]
            assert not lanes[lid]["has_traffic_control"] and lanes[lid]["signal_group"] is None
            assert lanes[lid]["lane_type"] == "VEHICLE"
        assert extra["slip_roads"][slip]["lanes"] == [split, slip, merge]
        assert extra["slip_roads"][slip]["control"] == "YIELD"
        assert extra["slip_roads"][slip]["crosswalk"]["control"] == "ZEBRA"
        # It leaves the approach upstream of the stop line and runs outside the junction.
        centre = np.asarray(extra["center"])
        line = np.asarray(lanes[split]["centerline"] + lanes[slip]["centerline"] + lanes[merge]["centerline"])
        assert np.linalg.norm(line[0] - centre) > SPLIT_M - 5
        assert not polygon.contains_points(line).any()
        stop_line = np.asarray(lanes[specs[network.in_edge(i)].car_lane(0)]["centerline"])[-1]
        assert np.linalg.norm(line[0] - centre) > np.linalg.norm(stop_line - centre) + 20
        # The main approach carries on past the split to the stop line.
        main = specs[network.in_edge(i)].car_lane(0)
        assert f"{specs[network.far_edge(i)].car_lane(1)}>{main}" in lanes[main]["predecessors"]
    # No right turn is left at the signal: right-turning traffic can only take the slip roads.
    assert not [lid for lid, ln in lanes.items()
                if ln["has_traffic_control"] and ln["turn_direction"] == "RIGHT"
                and ln.get("lane_type") == "VEHICLE"]


def test_the_slip_road_yields_at_its_merge_and_the_signal_does_not_control_it(large):
    inter, net, links, _ = large
    specs = {s.edge_id: s for s in network.edge_specs(inter)}
    for i in range(len(inter.arms)):
        r = right_target(inter, i)
        slip = net.getLane(specs[network.slip_edge(i)].car_lane(0))
        (merge,) = slip.getOutgoing()
        main = [c for c in net.getLane(specs[network.out_edge(r)].car_lane(0)).getOutgoing()]
        assert merge.getState() == "m" and {c.getState() for c in main} == {"M"}
        assert merge.getTLSID() == ""
    controlled = {lk.from_lane for lk in links}
    assert not any(network.slip_edge(i) in lane for lane in controlled for i in range(4))


def test_map_json_round_trips_lane_types_and_slip_turns(large, tmp_path):
    inter, _, _, doc = large
    path = tmp_path / "map.json"
    path.write_text(json.dumps(doc))
    loaded = mapjson.load(path)
    slip = next(iter(doc["INTERSECTION"]["slip_roads"]))
    assert loaded.lanes[slip].turn_direction == MOVE_RIGHT
    assert {ln.lane_type for ln in loaded.lanes.values()} == {"VEHICLE", "BIKE"}


@pytest.mark.parametrize("geometry,variant", [("large", 0), ("medium", 1), ("t_junction", 0),
                                              ("skewed", 0)])
def test_bicycle_lanes_and_their_signalised_crossings_are_in_the_map(geometry, variant, tmp_path):
    inter = make_intersection(geometry, variant, seed=1)
    assert inter.bike_lanes
    net, links, doc = _map(inter, tmp_path)
    lanes, extra = doc["LANE"], doc["INTERSECTION"]
    specs = {s.edge_id: s for s in network.edge_specs(inter)}
    bike_in = {specs[network.in_edge(i)].bike_lane() for i in range(len(inter.arms))}
    for lid in bike_in:
        assert lanes[lid]["lane_type"] == "BIKE"
        assert net.getLane(lid).allows("bicycle") and not net.getLane(lid).allows("passenger")
    # Cyclists may not ride in the car lanes.
    assert not net.getLane(specs[network.in_edge(0)].car_lane(0)).allows("bicycle")
    crossings = extra["bicycle_crossings"]
    assert {c["turn_direction"] for c in crossings.values()} >= {"S"}
    schedule = SignalSchedule(inter)
    bike_groups = {g for g in schedule.groups if g[1] == "B"}
    assert len(bike_groups) == len(inter.arms)
    for cid, crossing in crossings.items():
        lane = lanes[cid]
        assert lane["lane_type"] == "BIKE" and lane["is_intersection"] and lane["has_traffic_control"]
        assert lane["predecessors"][0] in bike_in
        assert lanes[lane["successors"][0]]["lane_type"] == "BIKE"
        arm = int(cid.split("_")[0][1:])
        assert crossing["signal_group"] == lane["signal_group"] == BIKE_GROUP_BASE + arm + 1
        # Every link SUMO gives the crossing is under that group.
        assert {network.group_id(lk.group) for lk in links
                if (lk.from_lane, lk.to_lane) == (lane["predecessors"][0], lane["successors"][0])} \
            == {crossing["signal_group"]}
    # Each bicycle group gets a green (next to its road's through movement) and is on the CAN bus.
    for g in bike_groups:
        assert any(p.group_states[g] in "Gg" for p in schedule.phases)
    frames = canlog.decode(canlog.controller_frames(schedule, 0, 1, 0.0))
    movements = {int(f["group_id"]): int(f["movement"]) for f in frames if f["name"] == "SG_STATE"}
    assert all(movements[network.group_id(g)] == 6 for g in bike_groups)


def test_the_first_medium_site_keeps_cyclists_in_the_kerb_lane(tmp_path):
    inter = make_intersection("medium", 0, seed=1)
    assert not inter.bike_lanes and not inter.bypass_right
    _, _, doc = _map(inter, tmp_path)
    assert not any("lane_type" in ln for ln in doc["LANE"].values())
    assert "bicycle_crossings" not in doc["INTERSECTION"]


@pytest.fixture(scope="module")
def large_run(tmp_path_factory):
    inter = make_intersection("large", 0, seed=1)
    work = tmp_path_factory.mktemp("large_run")
    return inter, simulate.run(inter, work, "medium", seed=3, duration_s=30.0, warmup_s=90.0), work


def test_right_turning_traffic_takes_the_slip_roads(large_run):
    inter, rec, _ = large_run
    used = rec.lanes_used
    for i in range(len(inter.arms)):
        r = right_target(inter, i)
        turning = [vid for vid, (_, lanes) in used.items()
                   if any(ln.startswith(network.far_edge(i) + "_") for ln in lanes)
                   and any(ln.startswith(network.exit_edge(r) + "_") for ln in lanes)]
        assert turning, f"nobody turned right from arm {i}"
        for vid in turning:
            lanes = used[vid][1]
            assert any(ln.startswith(network.slip_edge(i) + "_") for ln in lanes), vid
            assert not any(ln.startswith(network.in_edge(i) + "_") for ln in lanes), vid


def test_cyclists_ride_on_the_bicycle_lanes_and_cross_on_them(large_run):
    inter, rec, work = large_run
    net = network.read_net(work / "net.net.xml")
    specs = network.edge_specs(inter)
    bike_lanes = {s.bike_lane() for s in specs if s.bike_lane()}
    bike_internal = set()
    for lid in bike_lanes:
        for c in net.getLane(lid).getOutgoing():
            bike_internal.update(network.via_chain(net, c.getViaLaneID(), c.getToLane().getID()))
    cyclists = {vid: lanes for vid, (t, lanes) in rec.lanes_used.items() if t == "bicycle"}
    others = {vid: lanes for vid, (t, lanes) in rec.lanes_used.items() if t != "bicycle"}
    assert len(cyclists) >= 3
    for vid, lanes in cyclists.items():
        assert lanes <= bike_lanes | bike_internal, (vid, lanes - bike_lanes - bike_internal)
    assert sum(bool(lanes & bike_internal & {ln for ln in bike_internal if ln.startswith(":C_")})
               for lanes in cyclists.values()) >= 1, "no cyclist crossed the junction"
    assert not any(lanes & bike_lanes for lanes in others.values())


def test_a_large_recording_with_slip_roads_and_bicycles_passes_the_contract(large_run, tmp_path):
    from i2xsim import checks
    _, rec, _ = large_run
    folder = recording.write(rec, tmp_path / "rec")
    scene = recording.load(folder)
    checks.check_recording(folder, scene)
    # Vehicles on the slip roads lie on them (the contract only checks inside the junction).
    extra = mapjson.load_extra(folder / "map.json")
    slip_points = np.concatenate([scene.map.lanes[lid].centerline for s in extra["slip_roads"].values()
                                  for lid in s["lanes"]])
    xy = scene.states[..., :2][scene.valid]
    near = np.min(np.linalg.norm(xy[:, None] - slip_points[None, ::4], axis=2), axis=1) < 1.0
    assert near.sum() > 10
    assert MOVE_NAMES[MOVE_RIGHT] not in {MOVE_NAMES[d] for d in scene.light_directions}
