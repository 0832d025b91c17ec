"""Baselines behind the same evaluation, one mode each in the map frame:

- CV (`cv_last_displacement`): the last displacement, now minus the previous
  step's position, carried on (causal by construction: nothing after now);
- CV-velocity (`cv`): the velocity the recording or tracker gives at now (the
  runtime's CV fallback; on real recordings the loaders give causal backward
  differences, i2xsim.real.causal_velocity);
- CV-recorded (`cv_recorded`): a real recording's own velocity (SinD's smoothed
  tracks, which look at future frames), for comparison only;
- CV-lane: CV-velocity's speed carried along the lane.
"""
from __future__ import annotations

import math
from typing import Dict, List, Tuple

import numpy as np

from . import scene_types as st


def cv(frame: Dict[str, np.ndarray], t_f: int, dt: float) -> np.ndarray:
    """[N, 1, T_f, 2]: now + v * dt * (i + 1)."""
    pos = frame["agent_pose"][:, :2]
    vel = frame["meta_history_vel"][:, -1]
    steps = (np.arange(1, t_f + 1, dtype=np.float32) * dt)[None, :, None]
    return (pos[:, None, :] + vel[:, None, :] * steps)[:, None]


def cv_last_displacement(frame: Dict[str, np.ndarray], t_f: int) -> np.ndarray:
    """[N, 1, T_f, 2]: now + (now - previous) * (i + 1), from the model's own history
    input; an agent without a previous step stands still."""
    pos = frame["agent_pose"][:, :2]
    prev = frame["meta_history_pos"][:, -2]
    ok = (frame["agent_mask"][:, -1] > 0) & (frame["agent_mask"][:, -2] > 0)
    step = np.where(ok[:, None], pos - prev, np.float32(0.0))
    steps = np.arange(1, t_f + 1, dtype=np.float32)[None, :, None]
    return (pos[:, None, :] + step[:, None, :] * steps)[:, None]


def cv_recorded(frame: Dict[str, np.ndarray], t_f: int, dt: float) -> np.ndarray:
    """[N, 1, T_f, 2]: now + the recording's own velocity (frame["meta_recorded_vel"]) * dt * (i + 1)."""
    pos = frame["agent_pose"][:, :2]
    vel = frame["meta_recorded_vel"]
    steps = (np.arange(1, t_f + 1, dtype=np.float32) * dt)[None, :, None]
    return (pos[:, None, :] + vel[:, None, :] * steps)[:, None]


class LaneFollower:
    """CV along the lane: the agent's speed carried along the centreline it drives on.

    The lane is the nearest centreline point within max_offset_m whose direction is
    within max_angle of the heading; the path follows first successors. Agents
    with no such lane fall back to plain CV.
    """

    def __init__(self, m: st.MapData, max_offset_m: float = 3.0, max_angle: float = math.pi / 4):
        self.m, self.max_offset, self.max_angle = m, max_offset_m, max_angle
        self.ids = sorted(m.lanes)
        pts, owner, head = [], [], []
        for i, lid in enumerate(self.ids):
            c = np.asarray(m.lanes[lid].centerline, np.float64)
            if len(c) < 2:
                continue
            d = np.diff(c, axis=0)
            h = np.arctan2(d[:, 1], d[:, 0])
            pts.append(c[:-1])
            owner.append(np.full(len(c) - 1, i))
            head.append(h)
        self.pts = np.concatenate(pts)
        self.owner = np.concatenate(owner)
        self.head = np.concatenate(head)

    def _path(self, lane_idx: int, depth: int = 4) -> np.ndarray:
        lane = self.m.lanes[self.ids[lane_idx]]
        path = [np.asarray(lane.centerline, np.float64)]
        for _ in range(depth):
            nxt = [s for s in lane.successors if s in self.m.lanes]
            if not nxt:
                break
            lane = self.m.lanes[sorted(nxt)[0]]
            path.append(np.asarray(lane.centerline, np.float64)[1:])
        return np.concatenate(path)

    def predict(self, pos: np.ndarray, heading: float, speed: float, t_f: int, dt: float) -> np.ndarray | None:
        d = np.linalg.norm(self.pts - pos, axis=1)
        ang = np.abs((self.head - heading + math.pi) % (2 * math.pi) - math.pi)
        ok = (d <= self.max_offset) & (ang <= self.max_angle)
        if not ok.any():
            return None
        lane_idx = int(self.owner[np.argmin(np.where(ok, d, np.inf))])
        path = self._path(lane_idx)
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        # Arc length of the projection of pos onto the path.
        rel = pos - path[:-1]
        dirs = np.diff(path, axis=0)
        lens2 = np.maximum((dirs**2).sum(1), 1e-12)
        t = np.clip((rel * dirs).sum(1) / lens2, 0, 1)
        proj = path[:-1] + t[:, None] * dirs
        j = int(np.argmin(np.linalg.norm(proj - pos, axis=1)))
        s0 = cum[j] + t[j] * seg[j]
        s = s0 + speed * dt * np.arange(1, t_f + 1)
        out = np.stack([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])], axis=1)
        # Past the path's end, continue straight along its last direction.
        beyond = s > cum[-1]
        if beyond.any():
            last_dir = dirs[-1] / math.sqrt(lens2[-1])
            out[beyond] = path[-1] + (s[beyond] - cum[-1])[:, None] * last_dir
        return out


def cv_lane(frame: Dict[str, np.ndarray], follower: LaneFollower, t_f: int, dt: float) -> np.ndarray:
    base = cv(frame, t_f, dt)
    out = base.copy()
    pose = frame["agent_pose"]
    vel = frame["meta_history_vel"][:, -1]
    exists = frame["meta_exists"] > 0
    for i in np.nonzero(exists)[0]:
        speed = float(np.hypot(vel[i, 0], vel[i, 1]))
        pred = follower.predict(pose[i, :2].astype(np.float64), math.atan2(pose[i, 3], pose[i, 2]), speed, t_f, dt)
        if pred is not None:
            out[i, 0] = pred
    return out


BASELINES: List[Tuple[str, str]] = [("CV", "constant velocity"), ("CV-lane", "constant speed along the lane")]
