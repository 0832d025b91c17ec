"""SUMO network of an Intersection: plain XML -> netconvert -> net.xml, the
signal program as a tlLogic additional, and the map (MapData) read back."""
from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from .intersections import (ALL_RED_S, BIKE_LANE_WIDTH_M, ISLAND_M, KIND_OF_LETTER, MERGE_M,
                            MERGE_TAPER_M, MOVEMENT_OF_LETTER, SLIP_RADIUS_M, SPLIT_M, SPLIT_TAPER_M,
                            YELLOW_S, GroupKey,
                            Intersection, arm_point, clearance_after, ending_groups,
                            green_durations, group_id, has_slip, right_target)
from .scene import MOVE_UNKNOWN, Lane, MapData

SUMO_HOME = os.environ.get("SUMO_HOME", "/usr/share/sumo")
os.environ.setdefault("SUMO_HOME", SUMO_HOME)
if os.path.join(SUMO_HOME, "tools") not in sys.path:
    sys.path.append(os.path.join(SUMO_HOME, "tools"))

import sumolib  # noqa: E402

CENTRE = "C"
SIDEWALK_WIDTH_M = 2.5


def in_edge(arm_index: int) -> str:
    """The approach up to the stop line."""
    return f"a{arm_index}_in"


def out_edge(arm_index: int) -> str:
    """The exit from the junction (up to the slip road's merge, where there is one)."""
    return f"a{arm_index}_out"


def far_edge(arm_index: int) -> str:
    """The approach before a slip road's split."""
    return f"a{arm_index}_far"


def exit_edge(arm_index: int) -> str:
    """The exit after a slip road's merge."""
    return f"a{arm_index}_exit"


def slip_edge(arm_index: int) -> str:
    return f"a{arm_index}_slip"


def split_node(arm_index: int) -> str:
    return f"s{arm_index}"


def merge_node(arm_index: int) -> str:
    return f"m{arm_index}"


def merges_into(inter: Intersection, arm: int):
    """The arm whose slip road merges into this arm's exit, or None."""
    for i in range(len(inter.arms)):
        if has_slip(inter, i) and right_target(inter, i) == arm:
            return i
    return None


def first_edge(inter: Intersection, arm: int) -> str:
    return far_edge(arm) if has_slip(inter, arm) else in_edge(arm)


def last_edge(inter: Intersection, arm: int) -> str:
    return exit_edge(arm) if merges_into(inter, arm) is not None else out_edge(arm)


@dataclass
class EdgeSpec:
    edge_id: str
    from_node: str
    to_node: str
    kinds: List[str]  # per SUMO lane index, kerb first: "walk", "bike", "car"
    shape: List[Tuple[float, float]] = field(default_factory=list)
    priority: Optional[int] = None

    def car_lane(self, k: int) -> str:
        """SUMO lane id of the k-th vehicle lane from the kerb."""
        return f"{self.edge_id}_{[n for n, kind in enumerate(self.kinds) if kind == 'car'][k]}"

    def bike_lane(self) -> Optional[str]:
        return f"{self.edge_id}_{self.kinds.index('bike')}" if "bike" in self.kinds else None

    @property
    def num_cars(self) -> int:
        return self.kinds.count("car")


def _kinds(inter: Intersection, cars: int) -> List[str]:
    return (["walk"] if inter.pedestrians else []) + (["bike"] if inter.bike_lanes else []) + \
        ["car"] * cars


def _slip_shape(inter: Intersection, arm: int, widths: Dict[str, float]) -> List[Tuple[float, float]]:
    """The slip road's left edge (SUMO spreads its lanes to the right of the
    shape): in line with the approach's kerb lane at the split, tapering out
    past the island, a circular arc round the corner, and tapering back in
    onto the exit's kerb lane at the merge."""
    r = right_target(inter, arm)
    a_in, a_out = math.radians(inter.arms[arm].angle_deg), math.radians(inter.arms[r].angle_deg)
    u_in, u_out = np.array([math.cos(a_in), math.sin(a_in)]), np.array([math.cos(a_out), math.sin(a_out)])
    right_in = np.array([-u_in[1], u_in[0]])  # right of a driver heading to the centre
    right_out = np.array([u_out[1], -u_out[0]])  # right of a driver heading away from it
    n_in, n_out = len(inter.arms[arm].in_lanes), inter.arms[r].out_lanes
    main_w = sum(widths[k] for k in _kinds(inter, n_in))
    exit_w = sum(widths[k] for k in _kinds(inter, n_out))
    # Left edges of the far approach's kerb lane and of the exit's kerb car lane.
    kerb_in = n_in * widths["car"] + (widths["bike"] if inter.bike_lanes else 0.0)
    kerb_out = (n_out - 1) * widths["car"]
    start = u_in * SPLIT_M + right_in * kerb_in
    p0 = u_in * (SPLIT_M - SPLIT_TAPER_M) + right_in * (main_w + ISLAND_M)
    p1 = u_out * (MERGE_M - MERGE_TAPER_M) + right_out * (exit_w + ISLAND_M)
    end = u_out * MERGE_M + right_out * kerb_out
    d0, d1 = -u_in, u_out
    # Corner where the two straight parts meet; a fillet of SLIP_RADIUS_M replaces it.
    t = np.linalg.solve(np.stack([d0, -d1], axis=1), p1 - p0)
    corner = p0 + t[0] * d0
    turn = math.acos(max(-1.0, min(1.0, float(d0 @ d1))))
    tangent = SLIP_RADIUS_M * math.tan(turn / 2)
    arc0, arc1 = corner - d0 * tangent, corner + d1 * tangent
    if float((arc0 - p0) @ d0) < 0 or float((p1 - arc1) @ d1) < 0:
        raise ValueError(f"{inter.intersection_id}: slip road of arm {arm} does not fit")
    centre = arc0 + np.array([d0[1], -d0[0]]) * SLIP_RADIUS_M  # a right turn: to the right of d0
    a0 = math.atan2(*(arc0 - centre)[::-1])
    a1 = math.atan2(*(arc1 - centre)[::-1])
    sweep = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
    arc = [centre + SLIP_RADIUS_M * np.array([math.cos(a0 + sweep * f), math.sin(a0 + sweep * f)])
           for f in np.linspace(0, 1, 12)]
    return [tuple(np.round(q, 3)) for q in [start, p0] + arc + [p1, end]]


def edge_specs(inter: Intersection) -> List[EdgeSpec]:
    """Every edge, arm by arm: approach(es), slip road, exit(s)."""
    widths = {"walk": SIDEWALK_WIDTH_M, "bike": BIKE_LANE_WIDTH_M, "car": inter.lane_width_m}
    specs = []
    for i, arm in enumerate(inter.arms):
        n_in = len(arm.in_lanes)
        if has_slip(inter, i):
            # The slip lane is the kerb lane upstream; cyclists keep to the left of it
            # and ride on beside the island, so nobody crosses at the split.
            far = ["walk"] if inter.pedestrians else []
            far += ["car"] + (["bike"] if inter.bike_lanes else []) + ["car"] * n_in
            specs.append(EdgeSpec(far_edge(i), f"n{i}", split_node(i), far))
            specs.append(EdgeSpec(in_edge(i), split_node(i), CENTRE, _kinds(inter, n_in)))
            specs.append(EdgeSpec(slip_edge(i), split_node(i), merge_node(right_target(inter, i)),
                                  (["walk"] if inter.pedestrians else []) + ["car"],
                                  _slip_shape(inter, i, widths), priority=1))
        else:
            specs.append(EdgeSpec(in_edge(i), f"n{i}", CENTRE, _kinds(inter, n_in)))
        if merges_into(inter, i) is not None:
            specs.append(EdgeSpec(out_edge(i), CENTRE, merge_node(i), _kinds(inter, arm.out_lanes),
                                  priority=3))
            specs.append(EdgeSpec(exit_edge(i), merge_node(i), f"n{i}",
                                  _kinds(inter, arm.out_lanes), priority=3))
        else:
            specs.append(EdgeSpec(out_edge(i), CENTRE, f"n{i}", _kinds(inter, arm.out_lanes)))
    return specs


def connections(inter: Intersection) -> List[Tuple[int, int, int, int, str]]:
    """(from arm, vehicle lane, to arm, vehicle out lane, letter) for every turn
    at the centre."""
    result = []
    for i, arm in enumerate(inter.arms):
        for letter in "SLRU":
            lanes = [k for k, m in enumerate(arm.in_lanes) if letter in m]
            for j in inter.targets(i, letter):
                n_out = inter.arms[j].out_lanes
                if letter == "S":
                    # Through lanes map onto the outgoing lanes from the kerb outwards.
                    outs = [min(n, n_out - 1) for n in range(len(lanes))]
                elif letter == "R":
                    outs = [0] * len(lanes)
                elif letter == "U":
                    outs = [n_out - 1] * len(lanes)
                else:  # left: leftmost lanes onto leftmost outgoing lanes
                    outs = [max(n_out - len(lanes) + n, 0) for n in range(len(lanes))]
                for k, o in zip(lanes, outs):
                    result.append((i, k, j, o, letter))
    return result


def bike_connections(inter: Intersection) -> List[Tuple[int, int, str]]:
    """(from arm, to arm, letter) for the bicycle lanes at the centre: straight
    on and right (left-turning cyclists are not modelled)."""
    if not inter.bike_lanes:
        return []
    return [(i, j, letter) for i in range(len(inter.arms)) for letter in "SR"
            for j in inter.targets(i, letter)]


def side_connections(inter: Intersection, specs: Dict[str, EdgeSpec]) -> List[Tuple[str, str, str]]:
    """(from lane, to lane, role) at the split and merge nodes; role 'slip' for
    the slip road's own connections, 'lane' for the main road's."""
    result = []
    for i, arm in enumerate(inter.arms):
        if has_slip(inter, i):
            far, main, slip = specs[far_edge(i)], specs[in_edge(i)], specs[slip_edge(i)]
            result.append((far.car_lane(0), slip.car_lane(0), "slip"))
            for k in range(main.num_cars):
                result.append((far.car_lane(k + 1), main.car_lane(k), "lane"))
            if far.bike_lane():
                result.append((far.bike_lane(), main.bike_lane(), "lane"))
        m = merges_into(inter, i)
        if m is not None:
            out, ext, slip = specs[out_edge(i)], specs[exit_edge(i)], specs[slip_edge(m)]
            for k in range(out.num_cars):
                result.append((out.car_lane(k), ext.car_lane(k), "lane"))
            if out.bike_lane():
                result.append((out.bike_lane(), ext.bike_lane(), "lane"))
            # The slip road yields into the exit's kerb lane (its edge priority is lower).
            result.append((slip.car_lane(0), ext.car_lane(0), "slip"))
    return result


def _edge_xml(inter: Intersection, spec: EdgeSpec) -> str:
    attrs = (f'id="{spec.edge_id}" from="{spec.from_node}" to="{spec.to_node}" '
             f'numLanes="{len(spec.kinds) if inter.bypass_right else spec.num_cars}" '
             f'speed="{inter.speed_mps}" width="{inter.lane_width_m}"')
    if spec.priority is not None:
        attrs += f' priority="{spec.priority}"'
    if spec.shape:
        attrs += ' shape="' + " ".join(f"{x:g},{y:g}" for x, y in spec.shape) + '"'
    if inter.bypass_right:
        # Lanes spelled out: the far approach has its bicycle lane between two car lanes.
        lanes = []
        for n, kind in enumerate(spec.kinds):
            if kind == "walk":
                lanes.append(f'    <lane index="{n}" allow="pedestrian" width="{SIDEWALK_WIDTH_M}"/>')
            elif kind == "bike":
                lanes.append(f'    <lane index="{n}" allow="bicycle" width="{BIKE_LANE_WIDTH_M}"/>')
            else:
                lanes.append(f'    <lane index="{n}" disallow="pedestrian bicycle"/>')
        return f'  <edge {attrs}>\n' + "\n".join(lanes) + '\n  </edge>'
    if inter.pedestrians:
        attrs += f' sidewalkWidth="{SIDEWALK_WIDTH_M}"'
    if inter.bike_lanes:
        attrs += f' bikeLaneWidth="{BIKE_LANE_WIDTH_M}" disallow="bicycle"'
    return f"  <edge {attrs}/>"


def write_plain_xml(inter: Intersection, folder: Path) -> Dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    specs = {s.edge_id: s for s in edge_specs(inter)}
    nodes = [f'  <node id="{CENTRE}" x="0" y="0" type="traffic_light" tl="{CENTRE}"/>']
    for i, arm in enumerate(inter.arms):
        x, y = arm_point(arm, arm.length_m)
        nodes.append(f'  <node id="n{i}" x="{x:.3f}" y="{y:.3f}" type="dead_end"/>')
    for i, arm in enumerate(inter.arms):
        if has_slip(inter, i):
            x, y = arm_point(arm, SPLIT_M)
            nodes.append(f'  <node id="{split_node(i)}" x="{x:.3f}" y="{y:.3f}" type="priority"/>')
        if merges_into(inter, i) is not None:
            x, y = arm_point(arm, MERGE_M)
            nodes.append(f'  <node id="{merge_node(i)}" x="{x:.3f}" y="{y:.3f}" type="priority"/>')
    edges = [_edge_xml(inter, spec) for spec in specs.values()]
    cons = []
    for i, k, j, o, letter in connections(inter):
        fid, tid = specs[in_edge(i)].car_lane(k), specs[out_edge(j)].car_lane(o)
        cons.append(f'  <connection from="{in_edge(i)}" to="{out_edge(j)}" '
                    f'fromLane="{fid.rsplit("_", 1)[1]}" toLane="{tid.rsplit("_", 1)[1]}"/>')
    for i, j, _ in bike_connections(inter):
        fid, tid = specs[in_edge(i)].bike_lane(), specs[out_edge(j)].bike_lane()
        cons.append(f'  <connection from="{in_edge(i)}" to="{out_edge(j)}" '
                    f'fromLane="{fid.rsplit("_", 1)[1]}" toLane="{tid.rsplit("_", 1)[1]}"/>')
    for fid, tid, _ in side_connections(inter, specs):
        (fe, fl), (te, tl) = fid.rsplit("_", 1), tid.rsplit("_", 1)
        cons.append(f'  <connection from="{fe}" to="{te}" fromLane="{fl}" toLane="{tl}"/>')
    for i in range(len(inter.arms)):
        if has_slip(inter, i) and inter.pedestrians:
            # A zebra over the slip road at the split: drivers give way to pedestrians.
            cons.append(f'  <crossing node="{split_node(i)}" edges="{slip_edge(i)}" priority="true"/>')
    files = {"nod": folder / "net.nod.xml", "edg": folder / "net.edg.xml",
             "con": folder / "net.con.xml"}
    files["nod"].write_text("<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n")
    files["edg"].write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    files["con"].write_text("<connections>\n" + "\n".join(cons) + "\n</connections>\n")
    return files


def build_net(inter: Intersection, folder: Path) -> Path:
    files = write_plain_xml(inter, folder)
    net = folder / "net.net.xml"
    cmd = ["netconvert", "-n", str(files["nod"]), "-e", str(files["edg"]), "-x", str(files["con"]),
           "-o", str(net), "--offset.disable-normalization", "--no-turnarounds", "true",
           "--no-warnings", "--seed", "1"]
    if inter.pedestrians:
        cmd += ["--crossings.guess", "--walkingareas"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return net


@dataclass
class Link:
    index: int
    from_lane: str
    to_lane: str
    via_lanes: List[str]
    group: GroupKey  # (arm, kind); kind B for a bicycle lane's links
    letter: str  # S L R U, or P for a crosswalk


def read_net(net_path: Path):
    return sumolib.net.readNet(str(net_path), withInternal=True, withPedestrianConnections=True)


def _arm_of_edge(edge_id: str) -> int:
    return int(edge_id.split("_")[0][1:])


def signal_links(inter: Intersection, net) -> List[Link]:
    """Every link of the centre's signal with the group that controls it."""
    tls = net.getTLS(CENTRE)
    specs = {s.edge_id: s for s in edge_specs(inter)}
    group_of = {}
    for i, k, j, o, letter in connections(inter):
        group_of[(specs[in_edge(i)].car_lane(k), specs[out_edge(j)].car_lane(o))] = \
            (letter, (i, KIND_OF_LETTER[letter]))
    for i, j, letter in bike_connections(inter):
        group_of[(specs[in_edge(i)].bike_lane(), specs[out_edge(j)].bike_lane())] = (letter, (i, "B"))
    links = []
    for index, entries in sorted(tls.getLinks().items()):
        from_lane, to_lane, _ = entries[0]
        fid, tid = from_lane.getID(), to_lane.getID()
        if to_lane.getEdge().getFunction() == "crossing":
            crossed = to_lane.getEdge()._crossingEdges
            arm = _arm_of_edge(crossed[0].getID())
            links.append(Link(index, fid, tid, [tid], (arm, "P"), "P"))
            continue
        letter, group = group_of[(fid, tid)]
        conn = [c for c in from_lane.getOutgoing() if c.getToLane().getID() == tid][0]
        links.append(Link(index, fid, tid, via_chain(net, conn.getViaLaneID(), tid), group, letter))
    return links


def via_chain(net, via: str, to_lane: str) -> List[str]:
    """Internal lanes from a connection's via lane up to its target lane."""
    chain = []
    while via and via != to_lane:
        chain.append(via)
        outs = net.getLane(via).getOutgoing()
        via = outs[0].getViaLaneID() or outs[0].getToLane().getID() if outs else ""
    return chain


@dataclass
class Phase:
    duration: float
    group_states: Dict[GroupKey, str]  # 'G' 'g' 'y' 'r' per group


def phases(inter: Intersection) -> List[Phase]:
    """The cycle as SUMO phases (green, yellow, all-red per stage), starting at
    stage 0's green."""
    groups = sorted({g for s in inter.stages for g in s.green})
    greens = green_durations(inter)
    result = []
    for i, stage in enumerate(inter.stages):
        base = {g: stage.green.get(g, "r") for g in groups}
        result.append(Phase(greens[i], dict(base)))
        ending = ending_groups(inter, i)
        if clearance_after(inter, i):
            result.append(Phase(YELLOW_S, {g: ("y" if g in ending else s) for g, s in base.items()}))
            result.append(Phase(ALL_RED_S, {g: ("r" if g in ending else s) for g, s in base.items()}))
    total = sum(p.duration for p in result)
    assert abs(total - inter.cycle_s) < 1e-6, (total, inter.cycle_s)
    return result


def state_string(phase: Phase, links: List[Link]) -> str:
    return "".join(phase.group_states.get(link.group, "r") for link in links)


def write_tls_additional(inter: Intersection, links: List[Link], path: Path) -> None:
    lines = [f'<additional>\n  <tlLogic id="{CENTRE}" type="static" programID="i2x" '
             f'offset="{-inter.offset_s:g}">']
    for phase in phases(inter):
        lines.append(f'    <phase duration="{phase.duration:g}" state="{state_string(phase, links)}"/>')
    lines.append("  </tlLogic>\n</additional>\n")
    path.write_text("\n".join(lines))


def _resample(points: np.ndarray, step: float = 0.5) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return points[:1].copy()
    n = max(int(np.ceil(s[-1] / step)), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])], axis=1)


def _connector(net, fid: str, tid: str) -> np.ndarray:
    conn = [c for c in net.getLane(fid).getOutgoing() if c.getToLane().getID() == tid][0]
    chain = via_chain(net, conn.getViaLaneID(), tid)
    return np.concatenate([np.asarray(net.getLane(v).getShape(), dtype=float) for v in chain])


def build_map(inter: Intersection, net, links: List[Link]) -> Tuple[MapData, dict]:
    """Lanes (approach, exit and one connector per turn; slip roads and bicycle
    lanes where the site has them) plus extra facts for the map JSON: crosswalks,
    bicycle crossings, slip roads and the junction polygon."""
    lanes: Dict[str, Lane] = {}
    specs = edge_specs(inter)
    by_id = {s.edge_id: s for s in specs}
    typed = inter.bike_lanes  # only maps with bicycle lanes say which lane is which
    for spec in specs:
        road = [n for n, kind in enumerate(spec.kinds) if kind != "walk"]
        for n in road:
            lid = f"{spec.edge_id}_{n}"
            shape = np.asarray(net.getLane(lid).getShape(), dtype=float)
            lanes[lid] = Lane(lid, _resample(shape).astype(np.float32))
            if typed:
                lanes[lid].lane_type = "BIKE" if spec.kinds[n] == "bike" else "VEHICLE"
        for a, n in enumerate(road):
            lid = f"{spec.edge_id}_{n}"
            # SUMO counts lanes from the kerb; the left neighbour is the next index.
            lanes[lid].l_neighbor_id = f"{spec.edge_id}_{road[a + 1]}" if a + 1 < len(road) else None
            lanes[lid].r_neighbor_id = f"{spec.edge_id}_{road[a - 1]}" if a > 0 else None
    vehicle_links = {(lk.from_lane, lk.to_lane): lk for lk in links if lk.letter != "P"}
    turns = [(by_id[in_edge(i)].car_lane(k), by_id[out_edge(j)].car_lane(o), letter)
             for i, k, j, o, letter in connections(inter)]
    turns += [(by_id[in_edge(i)].bike_lane(), by_id[out_edge(j)].bike_lane(), letter)
              for i, j, letter in bike_connections(inter)]
    for fid, tid, letter in turns:
        cid = f"{fid}>{tid}"
        link = vehicle_links.get((fid, tid))
        lanes[cid] = Lane(cid, _resample(_connector(net, fid, tid)).astype(np.float32),
                          MOVEMENT_OF_LETTER[letter],
                          is_intersection=True, has_traffic_control=link is not None,
                          predecessors=[fid], successors=[tid],
                          signal_group=None if link is None else group_id(link.group))
        if typed:
            lanes[cid].lane_type = lanes[fid].lane_type
        lanes[fid].successors.append(cid)
        lanes[tid].predecessors.append(cid)
    # Split and merge nodes: the main road's connectors continue it (no turn);
    # the slip road's, like the slip road itself, are its right turn.
    slip_lanes = {by_id[slip_edge(i)].car_lane(0) for i in range(len(inter.arms))
                  if has_slip(inter, i)}
    for lid in slip_lanes:
        lanes[lid].turn_direction, lanes[lid].is_intersection = MOVEMENT_OF_LETTER["R"], True
    for fid, tid, role in side_connections(inter, by_id):
        cid = f"{fid}>{tid}"
        slip = role == "slip"
        lanes[cid] = Lane(cid, _resample(_connector(net, fid, tid)).astype(np.float32),
                          MOVEMENT_OF_LETTER["R"] if slip else MOVE_UNKNOWN,
                          is_intersection=slip, predecessors=[fid], successors=[tid],
                          lane_type=lanes[fid].lane_type)
        lanes[fid].successors.append(cid)
        lanes[tid].predecessors.append(cid)
    junction = net.getNode(CENTRE)
    polygon = np.asarray(junction.getShape(), dtype=float)
    centre = polygon.mean(axis=0)
    diameter = float(np.max(np.linalg.norm(polygon[:, None] - polygon[None], axis=2)))
    crosswalks = {}
    for lk in links:
        if lk.letter == "P":
            shape = np.asarray(net.getLane(lk.to_lane).getShape(), dtype=float)
            crosswalks[lk.to_lane] = {"centerline": np.round(shape, 3).tolist(),
                                      "width": net.getLane(lk.to_lane).getWidth(),
                                      "signal_group": group_id(lk.group)}
    extra = {"junction_polygon": np.round(polygon, 3).tolist(), "crosswalks": crosswalks}
    if inter.bike_lanes:
        # Where each bicycle lane crosses the junction beside the crosswalks (SUMO
        # has no separate bicycle crossing object: the bicycle lane's own
        # connectors are the crossing), with the signal group that controls it.
        extra["bicycle_crossings"] = {
            f"{fid}>{tid}": {"centerline": lanes[f"{fid}>{tid}"].centerline.round(3).tolist(),
                             "width": BIKE_LANE_WIDTH_M, "turn_direction": letter,
                             "signal_group": lanes[f"{fid}>{tid}"].signal_group}
            for fid, tid, letter in turns if lanes[fid].lane_type == "BIKE"}
    if inter.bypass_right:
        slips = {}
        for i in range(len(inter.arms)):
            if not has_slip(inter, i):
                continue
            r = right_target(inter, i)
            slip = by_id[slip_edge(i)].car_lane(0)
            entry = {"from_arm": i, "to_arm": r,
                     "lanes": [lanes[slip].predecessors[0], slip, lanes[slip].successors[0]],
                     "control": "YIELD"}  # at the merge; unsignalised
            zebras = [e for e in net.getEdges(withInternal=True) if e.getFunction() == "crossing"
                      and e.getID().startswith(f":{split_node(i)}_")]
            if zebras:
                lane = zebras[0].getLanes()[0]
                entry["crosswalk"] = {"id": lane.getID(), "control": "ZEBRA",
                                      "centerline": np.round(np.asarray(lane.getShape()), 3).tolist(),
                                      "width": lane.getWidth()}
            slips[slip] = entry
        extra["slip_roads"] = slips
    return MapData(lanes, centre.astype(np.float32), diameter), extra


def stop_line_heads(inter: Intersection, net, links: List[Link]) -> List[dict]:
    """One signal head per (approach, direction), as in the V2X-Seq light CSV."""
    heads = []
    specs = {s.edge_id: s for s in edge_specs(inter)}
    for i, arm in enumerate(inter.arms):
        for letter in "SLRU":
            lanes = [specs[in_edge(i)].car_lane(k) for k, m in enumerate(arm.in_lanes) if letter in m]
            if not lanes:
                continue
            ends = np.array([net.getLane(lid).getShape()[-1] for lid in lanes], dtype=float)
            pos = ends.mean(axis=0)
            heads.append({"position": pos, "direction": MOVEMENT_OF_LETTER[letter],
                          "lane_id": lanes[0], "group": (i, KIND_OF_LETTER[letter])})
    return heads
