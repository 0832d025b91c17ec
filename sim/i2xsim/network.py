"""SUMO network of an Intersection: plain XML -> netconvert -> net.xml, the
signal program as a tlLogic additional, and the map (MapData) read back."""
from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np

from .intersections import (ALL_RED_S, KIND_OF_LETTER, MOVEMENT_OF_LETTER, YELLOW_S, GroupKey,
                            Intersection, arm_point, clearance_after, ending_groups,
                            green_durations, group_id)
from .scene import Lane, MapData

SUMO_HOME = os.environ.get("SUMO_HOME", "/usr/share/sumo")
os.environ.setdefault("SUMO_HOME", SUMO_HOME)
if os.path.join(SUMO_HOME, "tools") not in sys.path:
    sys.path.append(os.path.join(SUMO_HOME, "tools"))

import sumolib  # noqa: E402

CENTRE = "C"
SIDEWALK_WIDTH_M = 2.5


def in_edge(arm_index: int) -> str:
    return f"a{arm_index}_in"


def out_edge(arm_index: int) -> str:
    return f"a{arm_index}_out"


def _lane_offset(inter: Intersection) -> int:
    return 1 if inter.pedestrians else 0  # SUMO puts the sidewalk at lane index 0


def connections(inter: Intersection) -> List[Tuple[int, int, int, int, str]]:
    """(from arm, vehicle lane, to arm, vehicle out lane, letter) for every turn."""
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


def write_plain_xml(inter: Intersection, folder: Path) -> Dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    off = _lane_offset(inter)
    nodes = [f'  <node id="{CENTRE}" x="0" y="0" type="traffic_light" tl="{CENTRE}"/>']
    edges = []
    for i, arm in enumerate(inter.arms):
        x, y = arm_point(arm, arm.length_m)
        nodes.append(f'  <node id="n{i}" x="{x:.3f}" y="{y:.3f}" type="dead_end"/>')
        walk = f' sidewalkWidth="{SIDEWALK_WIDTH_M}"' if inter.pedestrians else ""
        for eid, frm, to, n in ((in_edge(i), f"n{i}", CENTRE, len(arm.in_lanes)),
                                (out_edge(i), CENTRE, f"n{i}", arm.out_lanes)):
            edges.append(f'  <edge id="{eid}" from="{frm}" to="{to}" numLanes="{n}" '
                         f'speed="{inter.speed_mps}" width="{inter.lane_width_m}"{walk}/>')
    cons = []
    for i, k, j, o, letter in connections(inter):
        uncontrolled = inter.bypass_right and letter == "R"
        cons.append(f'  <connection from="{in_edge(i)}" to="{out_edge(j)}" fromLane="{k + off}" '
                    f'toLane="{o + off}"' + (' uncontrolled="true"' if uncontrolled else "") + "/>")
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
    group: GroupKey
    letter: str  # S L R U, or P for a crosswalk


def read_net(net_path: Path):
    return sumolib.net.readNet(str(net_path), withInternal=True, withPedestrianConnections=True)


def _arm_of_edge(edge_id: str) -> int:
    return int(edge_id.split("_")[0][1:])


def signal_links(inter: Intersection, net) -> List[Link]:
    """Every link of the centre's signal with the group that controls it."""
    tls = net.getTLS(CENTRE)
    letter_of = {}
    for i, k, j, o, letter in connections(inter):
        off = _lane_offset(inter)
        letter_of[(f"{in_edge(i)}_{k + off}", f"{out_edge(j)}_{o + off}")] = letter
    links = []
    for index, entries in sorted(tls.getLinks().items()):
        from_lane, to_lane, _ = entries[0]
        fid, tid = from_lane.getID(), to_lane.getID()
        if to_lane.getEdge().getFunction() == "crossing":
            crossed = to_lane.getEdge()._crossingEdges
            arm = _arm_of_edge(crossed[0].getID())
            links.append(Link(index, fid, tid, [tid], (arm, "P"), "P"))
            continue
        letter = letter_of[(fid, tid)]
        conn = [c for c in from_lane.getOutgoing() if c.getToLane().getID() == tid][0]
        links.append(Link(index, fid, tid, via_chain(net, conn.getViaLaneID(), tid),
                          (_arm_of_edge(fid), KIND_OF_LETTER[letter]), letter))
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


def build_map(inter: Intersection, net, links: List[Link]) -> Tuple[MapData, dict]:
    """Lanes (approach, exit and one connector per turn) plus extra facts for
    the map JSON: crosswalks, stop lines and the junction polygon."""
    lanes: Dict[str, Lane] = {}
    off = _lane_offset(inter)
    for i, arm in enumerate(inter.arms):
        for edge_id, n in ((in_edge(i), len(arm.in_lanes)), (out_edge(i), arm.out_lanes)):
            for k in range(n):
                lid = f"{edge_id}_{k + off}"
                shape = np.asarray(net.getLane(lid).getShape(), dtype=float)
                lanes[lid] = Lane(lid, _resample(shape).astype(np.float32))
            for k in range(n):
                lid = f"{edge_id}_{k + off}"
                # SUMO counts lanes from the kerb; the left neighbour is the next index.
                lanes[lid].l_neighbor_id = f"{edge_id}_{k + 1 + off}" if k + 1 < n else None
                lanes[lid].r_neighbor_id = f"{edge_id}_{k - 1 + off}" if k > 0 else None
    vehicle_links = {(lk.from_lane, lk.to_lane): lk for lk in links if lk.letter != "P"}
    for i, k, j, o, letter in connections(inter):
        fid, tid = f"{in_edge(i)}_{k + off}", f"{out_edge(j)}_{o + off}"
        conn = [c for c in net.getLane(fid).getOutgoing() if c.getToLane().getID() == tid][0]
        chain = via_chain(net, conn.getViaLaneID(), tid)
        pts = np.concatenate([np.asarray(net.getLane(v).getShape(), dtype=float) for v in chain])
        cid = f"{fid}>{tid}"
        link = vehicle_links.get((fid, tid))
        lanes[cid] = Lane(cid, _resample(pts).astype(np.float32), MOVEMENT_OF_LETTER[letter],
                          is_intersection=True, has_traffic_control=link is not None,
                          predecessors=[fid], successors=[tid],
                          signal_group=None if link is None else group_id(link.group))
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
    return MapData(lanes, centre.astype(np.float32), diameter), extra


def stop_line_heads(inter: Intersection, net, links: List[Link]) -> List[dict]:
    """One signal head per (approach, direction), as in the V2X-Seq light CSV."""
    heads = []
    off = _lane_offset(inter)
    for i, arm in enumerate(inter.arms):
        for letter in "SLRU":
            if inter.bypass_right and letter == "R":
                continue
            lanes = [f"{in_edge(i)}_{k + off}" for k, m in enumerate(arm.in_lanes) if letter in m]
            if not lanes:
                continue
            ends = np.array([net.getLane(lid).getShape()[-1] for lid in lanes], dtype=float)
            pos = ends.mean(axis=0)
            heads.append({"position": pos, "direction": MOVEMENT_OF_LETTER[letter],
                          "lane_id": lanes[0], "group": (i, KIND_OF_LETTER[letter])})
    return heads
