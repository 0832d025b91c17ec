"""Scene -> fixed-size model input tensors, in numpy float32.

The C++ runtime reproduces this file (DESIGN contract 3); model/PREPROCESSING.md
states every rule below in words. Deterministic by construction: every choice
sorts by a float32 key and breaks ties by the lower index.

Two stages, as the runtime runs them:
- `build_map` once per intersection: lane segments, the lane graph, the signal
  heads' static attributes, the maneuver intervals (the graph's static inputs);
- `build_frame` every cycle: agents, their history features, polar edges to
  their history, neighbours, lane segments and signal heads, light times.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from . import scene_types as st
from .config import NUM_AGENT_TYPES, NUM_MOVES, Geometry, Sizes, mode_bounds

F32 = np.float32


def polar_edges(q_pos, q_head, k_pos, k_head, dt_s, geo: Geometry) -> np.ndarray:
    """Edge features of key relative to query, in the query's local polar frame.

    Inputs broadcast against each other; positions [..., 2], headings [...].
    Returns [..., 6]: distance, cos/sin bearing, cos/sin relative heading, dt.
    """
    q_pos, k_pos = np.asarray(q_pos, F32), np.asarray(k_pos, F32)
    q_head, k_head = np.asarray(q_head, F32), np.asarray(k_head, F32)
    dx = k_pos[..., 0] - q_pos[..., 0]
    dy = k_pos[..., 1] - q_pos[..., 1]
    c, s = np.cos(q_head), np.sin(q_head)
    lx = c * dx + s * dy
    ly = c * dy - s * dx
    dist = np.sqrt(dx * dx + dy * dy)
    apart = dist > F32(1e-6)
    safe = np.where(apart, dist, F32(1.0))
    cos_b = np.where(apart, lx / safe, F32(1.0))
    sin_b = np.where(apart, ly / safe, F32(0.0))
    rel = k_head - q_head
    dt = np.broadcast_to(np.asarray(dt_s, F32), dist.shape)
    out = np.stack(
        [
            dist / F32(geo.dist_scale_m),
            cos_b,
            sin_b,
            np.cos(rel),
            np.sin(rel),
            dt / F32(geo.dt_scale_s),
        ],
        axis=-1,
    )
    return out.astype(F32)


def nearest_k(dist: np.ndarray, candidate: np.ndarray, k: int):
    """Per row, the k smallest distances among candidates; ties by lower index.

    dist, candidate: [R, C]. Returns index [R, k] int64 (0 where unused) and mask
    [R, k] float32.
    """
    rows, cols = dist.shape
    index = np.zeros((rows, k), np.int64)
    mask = np.zeros((rows, k), F32)
    order_cols = np.arange(cols)
    for r in range(rows):
        ok = np.nonzero(candidate[r])[0]
        if ok.size == 0:
            continue
        chosen = ok[np.lexsort((order_cols[ok], dist[r, ok]))][:k]
        index[r, : chosen.size] = chosen
        mask[r, : chosen.size] = 1.0
    return index, mask


@dataclass
class MapTensors:
    """The static stage: graph inputs plus the geometry the frame stage needs."""

    inputs: Dict[str, np.ndarray]
    segment_center: np.ndarray  # [M, 2] float32
    segment_heading: np.ndarray  # [M] float32
    segment_count: int
    light_slot_of: np.ndarray  # [L_scene] slot per scene head, -1 if cut
    light_known: np.ndarray  # [L_max] 1 where the head's position is known
    light_position: np.ndarray  # [L_max, 2]
    light_heading: np.ndarray  # [L_max]
    center: np.ndarray  # [2]
    diameter: float
    drivable: Optional["DrivableRaster"] = None
    counts: Dict[str, int] = field(default_factory=dict)


def _cut_polyline(points: np.ndarray, max_len: float):
    """Equal pieces of arc length at most max_len: (start, end, length) each, float64."""
    pts = np.asarray(points, np.float64)
    if pts.shape[0] < 2:
        return []
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(cum[-1])
    if total <= 0.0:
        return []
    n = max(1, int(math.ceil(total / max_len - 1e-9)))
    at = np.linspace(0.0, total, n + 1)
    xs = np.interp(at, cum, pts[:, 0])
    ys = np.interp(at, cum, pts[:, 1])
    return [((xs[i], ys[i]), (xs[i + 1], ys[i + 1]), total / n) for i in range(n)]


def _heading_near(points: np.ndarray, where: np.ndarray) -> float:
    pts = np.asarray(points, np.float64)
    if pts.shape[0] < 2:
        return 0.0
    i = int(np.argmin(np.linalg.norm(pts - where, axis=1)))
    i = min(i, pts.shape[0] - 2)
    d = pts[i + 1] - pts[i]
    return math.atan2(d[1], d[0])


TOPOLOGY_SLOTS = ("predecessor", "successor", "left", "right")


def lane_topology(m: st.MapData, kept: list, dist: np.ndarray, rows: int, n_pieces: Dict[str, int]):
    """[rows, 4] index and mask of each kept segment's predecessor, successor, left and right
    neighbour among the kept segments. kept[i] = (lane id, piece) of segment i. Within a lane
    the previous and next pieces; across lanes the last piece of the first (by id) predecessor
    lane kept, the first piece of the first successor lane kept; a neighbour lane's kept piece
    nearest by centre distance (ties: lower index). Absent: index 0, mask 0."""
    where = {key: i for i, key in enumerate(kept)}
    pieces: Dict[str, List[int]] = {}
    for i, (lane_id, piece) in enumerate(kept):
        pieces.setdefault(lane_id, []).append(i)
    index = np.zeros((rows, len(TOPOLOGY_SLOTS)), np.int64)
    mask = np.zeros((rows, len(TOPOLOGY_SLOTS)), F32)

    def first_kept(lane_ids, last: bool):
        for other in sorted(lane_ids):
            if other in pieces:
                return pieces[other][-1] if last else pieces[other][0]
        return None

    for i, (lane_id, piece) in enumerate(kept):
        lane = m.lanes[lane_id]
        pred = where.get((lane_id, piece - 1))
        if pred is None and piece == 0:
            pred = first_kept(lane.predecessors, last=True)
        succ = where.get((lane_id, piece + 1))
        if succ is None and piece == n_pieces[lane_id] - 1:
            succ = first_kept(lane.successors, last=False)
        sides = []
        for nb in (lane.l_neighbor_id, lane.r_neighbor_id):
            cands = pieces.get(nb, []) if nb is not None else []
            sides.append(min(cands, key=lambda j: (dist[i, j], j)) if cands else None)
        for slot, j in enumerate([pred, succ, *sides]):
            if j is not None and j != i:
                index[i, slot], mask[i, slot] = j, 1.0
    return index, mask


def build_map(scene: st.Scene, sizes: Sizes, geo: Geometry) -> MapTensors:
    """Static inputs from the scene's map and signal heads (once per intersection)."""
    # A recording without a map (VTP-TL) gets no lanes, the origin as centre and D = 30 m.
    m = scene.map if scene.map is not None else st.MapData(lanes={}, center=np.zeros(2, np.float32), diameter=30.0)
    center = np.asarray(m.center, np.float64)
    controlled = set(scene.light_lane_ids)
    starts, ends, lengths, attrs = [], [], [], []
    seg_lane: list = []  # (lane id, piece index) of every segment, for the lane topology
    for lane_id in sorted(m.lanes):
        lane = m.lanes[lane_id]
        for piece, (start, end, length) in enumerate(_cut_polyline(lane.centerline, geo.segment_length_m)):
            seg_lane.append((lane_id, piece))
            turn = np.zeros(NUM_MOVES)
            turn[lane.turn_direction if 0 <= lane.turn_direction < NUM_MOVES else 0] = 1.0
            attrs.append(
                [
                    length / geo.segment_length_m,
                    float(lane.is_intersection),
                    float(lane.has_traffic_control),
                    float(lane_id in controlled),
                    *turn,
                ]
            )
            starts.append(start)
            ends.append(end)
            lengths.append(length)
    starts, ends = np.asarray(starts).reshape(-1, 2), np.asarray(ends).reshape(-1, 2)
    centers = (starts + ends) / 2.0
    headings = np.arctan2(ends[:, 1] - starts[:, 1], ends[:, 0] - starts[:, 0])
    total_segments = centers.shape[0]
    keep = np.arange(total_segments)
    if total_segments > sizes.m_max:
        d = np.linalg.norm(centers - center, axis=1).astype(F32)
        keep = np.sort(np.lexsort((keep, d))[: sizes.m_max])
    count = keep.size
    M = sizes.m_max
    seg_center = np.zeros((M, 2), F32)
    seg_heading = np.zeros((M,), F32)
    lane_attr = np.zeros((M, 4 + NUM_MOVES), F32)
    lane_mask = np.zeros((M,), F32)
    seg_center[:count] = centers[keep]
    seg_heading[:count] = headings[keep]
    lane_attr[:count] = np.asarray(attrs, F32).reshape(-1, 4 + NUM_MOVES)[keep]
    lane_mask[:count] = 1.0

    # Lane graph: nearest segments within the lane radius, self excluded.
    diff = seg_center[:, None, :] - seg_center[None, :, :]
    dist = np.sqrt(diff[..., 0] * diff[..., 0] + diff[..., 1] * diff[..., 1])
    cand = (lane_mask[:, None] > 0) & (lane_mask[None, :] > 0) & (dist <= F32(geo.lane_radius_m))
    np.fill_diagonal(cand, False)
    topo = sizes.topology_slots
    ll_index, ll_mask = nearest_k(dist, cand, sizes.k_lane_lane - topo)
    if topo:
        n_pieces: Dict[str, int] = {}
        for lane_id, _ in seg_lane:
            n_pieces[lane_id] = n_pieces.get(lane_id, 0) + 1
        t_index, t_mask = lane_topology(m, [seg_lane[i] for i in keep], dist, M, n_pieces)
        ll_index = np.concatenate([t_index, ll_index], axis=1)
        ll_mask = np.concatenate([t_mask, ll_mask], axis=1)
    ll_edge = polar_edges(
        seg_center[:, None, :], seg_heading[:, None], seg_center[ll_index], seg_heading[ll_index], 0.0, geo
    )
    ll_edge *= ll_mask[..., None]

    # Signal heads: the l_max nearest the centre keep their scene order.
    L = scene.light_positions.shape[0]
    lpos = np.asarray(scene.light_positions, np.float64).reshape(L, 2)
    slots = np.arange(L)
    if L > sizes.l_max:
        d = np.linalg.norm(lpos - center, axis=1).astype(F32)
        slots = np.sort(np.lexsort((slots, d))[: sizes.l_max])
    slot_of = np.full((L,), -1, np.int64)
    slot_of[slots] = np.arange(slots.size)
    light_dir = np.zeros((sizes.l_max, NUM_MOVES), F32)
    light_position = np.zeros((sizes.l_max, 2), F32)
    light_heading = np.zeros((sizes.l_max,), F32)
    light_known = np.zeros((sizes.l_max,), F32)  # real recordings may not say where a head is
    for slot, l in enumerate(slots):
        move = int(scene.light_directions[l])
        light_dir[slot, move if 0 <= move < NUM_MOVES else 0] = 1.0
        if not np.all(np.isfinite(lpos[l])):
            continue  # position and heading stay 0; the frame stage masks the slot
        light_known[slot] = 1.0
        light_position[slot] = lpos[l]
        lane = m.lanes.get(scene.light_lane_ids[l]) if l < len(scene.light_lane_ids) else None
        if lane is not None:
            light_heading[slot] = _heading_near(lane.centerline, lpos[l])
        else:  # traffic at a head drives towards the centre
            light_heading[slot] = math.atan2(center[1] - lpos[l][1], center[0] - lpos[l][0])

    bounds = np.asarray(
        [[lo, min(hi, geo.mode_bound_cap_m)] for lo, hi in mode_bounds(m.diameter, sizes.k)], F32
    ) / F32(geo.mode_bound_scale_m)

    inputs = {
        "lane_attr": lane_attr,
        "lane_mask": lane_mask,
        "lane_nbr_index": ll_index,
        "lane_nbr_edge": ll_edge.astype(F32),
        "lane_nbr_mask": ll_mask,
        "light_dir": light_dir,
        "mode_bounds": bounds,
    }
    return MapTensors(
        inputs=inputs,
        segment_center=seg_center,
        segment_heading=seg_heading,
        segment_count=count,
        light_slot_of=slot_of,
        light_known=light_known,
        light_position=light_position,
        light_heading=light_heading,
        center=center.astype(F32),
        diameter=float(m.diameter),
        counts={"segments_cut": int(total_segments - count), "lights_cut": int(L - slots.size)},
    )


def light_times(colors: np.ndarray, remaining: np.ndarray, geo: Geometry):
    """Per head [L, 3] seconds for red, green, yellow (see LIGHT_TIME_FEATURES) and mask [L]."""
    L = colors.shape[0]
    horizon = F32(geo.light_horizon_s)
    out = np.zeros((L, 3), F32)
    mask = np.zeros((L,), F32)
    rem = np.clip(np.asarray(remaining, F32), F32(0.0), horizon)
    for l in range(L):
        if colors[l, 0] == st.LIGHT_UNKNOWN:
            continue
        mask[l] = 1.0
        for j, colour in enumerate((st.LIGHT_RED, st.LIGHT_GREEN, st.LIGHT_YELLOW)):
            if colors[l, 0] == colour:
                out[l, j] = -rem[l, 0]
                continue
            t = rem[l, 0]
            value = horizon
            for nxt in (1, 2):
                if colors[l, nxt] == colour:
                    value = t
                    break
                t = t + rem[l, nxt]
            out[l, j] = min(value, horizon)
    return out, mask


def select_agents(scene: st.Scene, now: int, n_max: int, center: np.ndarray):
    """Agents valid at `now`; beyond n_max the nearest to the centre stay. Sorted by track id."""
    present = np.nonzero(scene.valid[:, now])[0]
    cut = 0
    if present.size > n_max:
        pos = scene.states[present, now, : 2].astype(F32)
        d = np.sqrt(((pos - center.astype(F32)) ** 2).sum(axis=1))
        keep = present[np.lexsort((present, d))[:n_max]]
        cut = int(present.size - n_max)
        present = keep
    order = np.argsort(scene.agent_ids[present], kind="stable")
    return present[order], cut


def build_frame(
    scene: st.Scene,
    map_t: MapTensors,
    sizes: Sizes,
    geo: Geometry,
    now: Optional[int] = None,
    n_max: Optional[int] = None,
    history_valid: Optional[np.ndarray] = None,
) -> Dict[str, np.ndarray]:
    """Per-cycle inputs at step `now` (default: the scene's last history step).

    history_valid, if given, is a [N_scene, T] mask ANDed with scene.valid before
    anything is read (for the data-loss robustness study). Keys starting with
    "target_" or "meta_" are not graph inputs.
    """
    now = scene.history_steps - 1 if now is None else now
    n_max = sizes.n_max if n_max is None else n_max
    T, K = sizes.t_h, sizes.k
    valid_all = scene.valid if history_valid is None else (scene.valid & history_valid)
    valid_all = valid_all.copy()
    valid_all[:, now] = scene.valid[:, now]  # "now" defines who is present
    agents, cut = select_agents(scene, now, n_max, map_t.center)
    n = agents.size
    steps = np.arange(now - T + 1, now + 1)
    in_range = steps >= 0
    steps_c = np.clip(steps, 0, None)

    st_h = scene.states[agents][:, steps_c].astype(F32)  # [n, T, 7]
    val = valid_all[agents][:, steps_c] & in_range[None, :]
    pos = st_h[..., st.STATE_X : st.STATE_Y + 1]
    head = st_h[..., st.STATE_HEADING]
    vx, vy = st_h[..., st.STATE_VX], st_h[..., st.STATE_VY]

    speed = np.sqrt(vx * vx + vy * vy)
    c, s = np.cos(head), np.sin(head)
    moving = speed > F32(geo.still_speed_mps)
    safe_speed = np.where(moving, speed, F32(1.0))
    cos_v = np.where(moving, (c * vx + s * vy) / safe_speed, F32(1.0))
    sin_v = np.where(moving, (c * vy - s * vx) / safe_speed, F32(0.0))

    prev_ok = np.zeros_like(val)
    prev_ok[:, 1:] = val[:, 1:] & val[:, :-1]
    dpos = np.zeros_like(pos)
    dpos[:, 1:] = pos[:, 1:] - pos[:, :-1]
    dpos = np.where(prev_ok[..., None], dpos, F32(0.0))
    step = np.sqrt(dpos[..., 0] * dpos[..., 0] + dpos[..., 1] * dpos[..., 1])
    stepped = step > F32(geo.still_step_m)
    safe_step = np.where(stepped, step, F32(1.0))
    cos_d = np.where(stepped, (c * dpos[..., 0] + s * dpos[..., 1]) / safe_step, F32(1.0))
    sin_d = np.where(stepped, (c * dpos[..., 1] - s * dpos[..., 0]) / safe_step, F32(0.0))

    types = np.zeros((n, NUM_AGENT_TYPES), F32)
    t_idx = np.clip(scene.agent_types[agents].astype(np.int64), 0, NUM_AGENT_TYPES - 1)
    types[np.arange(n), t_idx] = 1.0
    feat = np.concatenate(
        [
            (speed / F32(geo.speed_scale_mps))[..., None],
            cos_v[..., None],
            sin_v[..., None],
            (st_h[..., st.STATE_LENGTH] / F32(geo.length_scale_m))[..., None],
            (st_h[..., st.STATE_WIDTH] / F32(geo.width_scale_m))[..., None],
            np.broadcast_to(types[:, None, :], (n, T, NUM_AGENT_TYPES)),
            (step / F32(geo.step_scale_m))[..., None],
            cos_d[..., None],
            sin_d[..., None],
        ],
        axis=-1,
    ).astype(F32)
    feat = np.where(val[..., None], feat, F32(0.0))

    now_pos, now_head = pos[:, -1], head[:, -1]
    dt_hist = (np.arange(T, dtype=F32) - F32(T - 1)) * F32(geo.dt_s)
    hist_edge = polar_edges(now_pos[:, None], now_head[:, None], pos, head, dt_hist[None, :], geo)
    hist_edge = np.where(val[..., None], hist_edge, F32(0.0))

    # Agent-agent: nearest within the radius, self excluded.
    dx = now_pos[:, None, 0] - now_pos[None, :, 0]
    dy = now_pos[:, None, 1] - now_pos[None, :, 1]
    dist = np.sqrt(dx * dx + dy * dy)
    cand = dist <= F32(geo.radius_m)
    np.fill_diagonal(cand, False)
    nb_idx, nb_mask = nearest_k(dist, cand, sizes.k_agents)
    nb_edge = polar_edges(now_pos[:, None], now_head[:, None], now_pos[nb_idx], now_head[nb_idx], 0.0, geo)
    nb_edge *= nb_mask[..., None]

    # Agent-lane: nearest segment centres within the lane radius.
    sc = map_t.segment_center
    lx = now_pos[:, None, 0] - sc[None, :, 0]
    ly = now_pos[:, None, 1] - sc[None, :, 1]
    ldist = np.sqrt(lx * lx + ly * ly)
    lcand = (map_t.inputs["lane_mask"][None, :] > 0) & (ldist <= F32(geo.lane_radius_m))
    ln_idx, ln_mask = nearest_k(ldist, lcand, sizes.k_lanes)
    ln_edge = polar_edges(
        now_pos[:, None], now_head[:, None], sc[ln_idx], map_t.segment_heading[ln_idx], 0.0, geo
    )
    ln_edge *= ln_mask[..., None]

    # Signal heads: every slot, masked where absent or its colour is unknown.
    L = sizes.l_max
    colors = np.zeros((L, 3), np.int8)
    remaining = np.zeros((L, 3), F32)
    for l, slot in enumerate(map_t.light_slot_of):
        if slot >= 0:
            colors[slot] = scene.light_colors[now, l]
            remaining[slot] = scene.light_remaining[now, l]
    l_time, l_mask = light_times(colors, remaining, geo)
    l_mask = l_mask * map_t.light_known
    l_time = l_time * l_mask[:, None]
    lt_edge = polar_edges(
        now_pos[:, None], now_head[:, None], map_t.light_position[None], map_t.light_heading[None], 0.0, geo
    )
    lt_edge = lt_edge * l_mask[None, :, None]

    # Pad every agent tensor to n_max.
    def pad(a, fill=0):
        out = np.full((n_max,) + a.shape[1:], fill, a.dtype)
        out[:n] = a
        return out

    pose = np.stack([now_pos[:, 0], now_pos[:, 1], np.cos(now_head), np.sin(now_head)], axis=-1).astype(F32)
    frame = {
        "agent_feat": pad(feat),
        "agent_mask": pad(val.astype(F32)),
        "hist_edge": pad(hist_edge),
        "agent_nbr_index": pad(nb_idx),
        "agent_nbr_edge": pad(nb_edge.astype(F32)),
        "agent_nbr_mask": pad(nb_mask),
        "lane_index": pad(ln_idx),
        "lane_edge": pad(ln_edge.astype(F32)),
        "lane_edge_mask": pad(ln_mask),
        "light_edge": pad(lt_edge.astype(F32)),
        "light_time": l_time,
        "light_mask": l_mask,
        "agent_pose": pad(pose),
    }

    # Targets and bookkeeping (not graph inputs).
    fut_steps = np.arange(now + 1, now + 1 + sizes.t_f)
    fut_in = fut_steps < scene.num_steps
    fut_c = np.clip(fut_steps, 0, scene.num_steps - 1)
    fut_map = scene.states[agents][:, fut_c, :2].astype(F32)
    fut_mask = scene.valid[agents][:, fut_c] & fut_in[None, :]
    rel = fut_map - now_pos[:, None, :]
    fut_local = np.stack(
        [c[:, -1:] * rel[..., 0] + s[:, -1:] * rel[..., 1], c[:, -1:] * rel[..., 1] - s[:, -1:] * rel[..., 0]],
        axis=-1,
    )
    frame["target_local"] = pad(np.where(fut_mask[..., None], fut_local, F32(0.0)).astype(F32))
    frame["target_map"] = pad(np.where(fut_mask[..., None], fut_map, F32(0.0)).astype(F32))
    frame["target_mask"] = pad(fut_mask.astype(F32))
    frame["meta_agent_ids"] = pad(scene.agent_ids[agents].astype(np.int64), -1)
    frame["meta_agent_types"] = pad(scene.agent_types[agents].astype(np.int64), -1)
    frame["meta_exists"] = pad(np.ones((n,), F32))
    frame["meta_near_change"] = pad(_near_light_change(scene, agents, now, now_pos).astype(F32))
    frame["meta_history_vel"] = pad(np.stack([vx, vy], axis=-1).astype(F32))
    frame["meta_history_pos"] = pad(np.where(val[..., None], pos, F32(0.0)).astype(F32))
    if scene.recorded_velocity is not None:
        frame["meta_recorded_vel"] = pad(scene.recorded_velocity[agents, now].astype(F32))
    frame["meta_agents_cut"] = np.asarray(cut, np.int64)
    return frame


def _near_light_change(scene: st.Scene, agents, now, now_pos, window_s: float = 3.0) -> np.ndarray:
    """Per agent: its nearest signal head changes colour within window_s before or after now."""
    L = scene.light_positions.shape[0]
    out = np.zeros((agents.size,), bool)
    if L == 0 or not np.isfinite(scene.light_positions).all():
        return out
    d = np.linalg.norm(now_pos[:, None, :] - scene.light_positions[None].astype(F32), axis=-1)
    nearest = np.argmin(d, axis=1)
    back = max(0, now - int(round(window_s / scene.dt)))
    for i, l in enumerate(nearest):
        changed_before = scene.light_colors[back, l, 0] != scene.light_colors[now, l, 0]
        rem = scene.light_remaining[now, l, 0]
        out[i] = bool(changed_before or (0.0 <= rem <= window_s))
    return out


# lane_mask stays out of the graph: a padding segment is never an index target and
# has no lane-graph neighbours, so the masks below already exclude it.
GRAPH_INPUTS_STATIC = ["lane_attr", "lane_nbr_index", "lane_nbr_edge", "lane_nbr_mask", "light_dir", "mode_bounds"]
GRAPH_INPUTS_FRAME = [
    "agent_feat",
    "agent_mask",
    "hist_edge",
    "agent_nbr_index",
    "agent_nbr_edge",
    "agent_nbr_mask",
    "lane_index",
    "lane_edge",
    "lane_edge_mask",
    "light_edge",
    "light_time",
    "light_mask",
    "agent_pose",
]
GRAPH_INPUTS = GRAPH_INPUTS_STATIC + GRAPH_INPUTS_FRAME
