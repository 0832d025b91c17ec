"""Physics and traffic-rule metrics of predicted paths (numpy), for any predictor
and for the ground truth itself on the same agents and horizon.

- Implied acceleration and jerk: the path is the present position followed by
  the T_f predicted points, dt apart; acceleration at a step is the second
  difference |p[t+1] - 2 p[t] + p[t-1]| / dt^2, jerk the third difference / dt^3.
  Reported as the median and 95th percentile over every step of every mode, and
  (the planner's view of the most likely path) the median over agents of the top
  mode's per-path median acceleration.
- Off the drivable area: the share of predicted points farther than
  `off_margin_m` from the lanes widened by the raster's half width (losses.DrivableRaster).
- Red stop-line crossings: a path crosses a head's stop line between two steps
  when it passes, in the head's direction, the line through the stop position
  across the head's heading within `stop_half_width_m` of it; the crossing is a
  red crossing when that head shows red at the later step (the recording's own
  signal states over the future). A mode's crossing counts against it only where
  the ground truth does not cross red (the agent did not run the red itself).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional

import numpy as np

STOP_HALF_WIDTH_M = 1.5  # half a lane: a head's stop line is its own lane's
OFF_MARGIN_M = 0.25  # half a raster cell: below it a point is on the drivable area


def with_start(paths: np.ndarray, start: np.ndarray) -> np.ndarray:
    """paths [N, K, T, 2], start [N, 2] -> [N, K, T + 1, 2] (the present position first)."""
    n, k = paths.shape[:2]
    head = np.broadcast_to(start[:, None, None, :], (n, k, 1, 2))
    return np.concatenate([head, paths], axis=2)


def implied_acceleration(paths: np.ndarray, start: np.ndarray, dt: float) -> np.ndarray:
    """[N, K, T - 1] m/s^2 (second differences from the present position on)."""
    p = with_start(paths, start).astype(np.float64)
    return np.linalg.norm(np.diff(p, n=2, axis=2), axis=-1) / dt**2


def implied_jerk(paths: np.ndarray, start: np.ndarray, dt: float) -> np.ndarray:
    """[N, K, T - 2] m/s^3 (third differences from the present position on)."""
    p = with_start(paths, start).astype(np.float64)
    return np.linalg.norm(np.diff(p, n=3, axis=2), axis=-1) / dt**3


def off_drivable(paths: np.ndarray, raster, margin_m: float = OFF_MARGIN_M) -> np.ndarray:
    """[N, K, T] bool: the point's distance to the drivable area (nearest raster cell) exceeds margin_m.
    Outside the raster's grid a point is off."""
    h, w = raster.distance.shape
    cell = np.round((paths - raster.origin.astype(np.float64)) / raster.resolution_m).astype(np.int64)
    cx, cy = cell[..., 0], cell[..., 1]
    inside = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
    dist = raster.distance[np.clip(cy, 0, h - 1), np.clip(cx, 0, w - 1)]
    return ~inside | (dist > margin_m)


@dataclass
class StopLines:
    """The heads whose stop line and colours are known: positions [L, 2], headings [L]
    (radians, the direction of travel through the line), red [T, L] bool per path step."""

    position: np.ndarray
    heading: np.ndarray
    red: np.ndarray


def red_crossings(paths: np.ndarray, start: np.ndarray, stops: StopLines,
                  half_width_m: float = STOP_HALF_WIDTH_M) -> np.ndarray:
    """[N, K] bool: the path crosses some head's stop line while that head is red.
    stops.red[t] is the colour at predicted step t (the point paths[:, :, t])."""
    n, k = paths.shape[:2]
    if stops.position.shape[0] == 0:
        return np.zeros((n, k), bool)
    p = with_start(paths, start).astype(np.float64)  # [N, K, T+1, 2]
    u = np.stack([np.cos(stops.heading), np.sin(stops.heading)], axis=-1)  # [L, 2] along travel
    rel = p[..., None, :] - stops.position[None, None, None].astype(np.float64)  # [N, K, T+1, L, 2]
    along = (rel * u).sum(-1)  # signed distance past the line
    across = np.abs(rel[..., 0] * u[:, 1] - rel[..., 1] * u[:, 0])
    before, after = along[:, :, :-1], along[:, :, 1:]
    crossed = (before < 0) & (after >= 0)
    # Where it crosses, it must be within the line's width (interpolated lateral offset).
    frac = np.where(crossed, -before / np.maximum(after - before, 1e-9), 0.0)
    lateral = across[:, :, :-1] + frac * (across[:, :, 1:] - across[:, :, :-1])
    on_line = crossed & (lateral <= half_width_m)
    red = stops.red[None, None, : on_line.shape[2]]  # [1, 1, T, L]
    return np.any(on_line & red, axis=(2, 3))


class PhysicsAccumulator:
    """Collects the metrics above over scenes for one predictor."""

    def __init__(self):
        self.accel: List[np.ndarray] = []
        self.jerk: List[np.ndarray] = []
        self.top_accel: List[np.ndarray] = []
        self.off: List[np.ndarray] = []
        self.red_modes: List[np.ndarray] = []  # per agent-mode, agents whose ground truth is clean
        self.red_any: List[np.ndarray] = []  # per agent-mode, every agent

    def add(self, paths: np.ndarray, probs: Optional[np.ndarray], start: np.ndarray, dt: float,
            raster=None, stops: Optional[StopLines] = None, gt_red: Optional[np.ndarray] = None) -> None:
        """paths [n, K, T, 2] of the scored agents; probs [n, K] or None (one mode or unordered: mode 0);
        gt_red [n] bool: the ground truth crosses red (its modes are not counted against it)."""
        if paths.shape[0] == 0:
            return
        acc = implied_acceleration(paths, start, dt)
        self.accel.append(acc.ravel())
        if paths.shape[2] >= 3:
            self.jerk.append(implied_jerk(paths, start, dt).ravel())
        top = np.argmax(probs, axis=1) if probs is not None else np.zeros(paths.shape[0], np.int64)
        self.top_accel.append(np.median(acc[np.arange(paths.shape[0]), top], axis=-1))
        if raster is not None:
            self.off.append(off_drivable(paths, raster).ravel())
        if stops is not None:
            red = red_crossings(paths, start, stops)
            self.red_any.append(red.ravel())
            clean = np.ones(paths.shape[0], bool) if gt_red is None else ~gt_red
            self.red_modes.append(red[clean].ravel())

    def result(self) -> Dict[str, float]:
        def stat(parts, fn):
            v = np.concatenate(parts) if parts else np.zeros(0)
            return float(fn(v)) if v.size else float("nan")

        return {
            "accel_median": stat(self.accel, np.median),
            "accel_p95": stat(self.accel, lambda v: np.percentile(v, 95)),
            "jerk_median": stat(self.jerk, np.median),
            "jerk_p95": stat(self.jerk, lambda v: np.percentile(v, 95)),
            "top_mode_accel_median": stat(self.top_accel, np.median),
            "off_drivable_rate": stat(self.off, np.mean),
            "red_crossing_rate": stat(self.red_any, np.mean),
            "red_crossing_rate_gt_clean": stat(self.red_modes, np.mean),
            "red_checked": int(sum(v.size for v in self.red_any)),
        }
