"""Observation mode: makes exact simulator tracks look like roadside perception.

An RSU sensor at one corner of the intersection sees each agent with Gaussian
position noise (default sigma 0.2 m per axis), heading noise, velocity noise,
random drop-outs (single steps and short bursts), and not at all while a bus or
truck stands between the sensor and the agent (2-D occlusion by the large
vehicle's footprint). The ground truth stays in the input scene untouched.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from .scene import AGENT_BUS, AGENT_TRUCK, STATE_HEADING, STATE_LENGTH, STATE_VX, STATE_VY, \
    STATE_WIDTH, STATE_X, STATE_Y, Scene


@dataclass
class ObservationModel:
    position_sigma_m: float = 0.2
    heading_sigma_rad: float = 0.05
    velocity_sigma_mps: float = 0.2
    dropout_prob: float = 0.02  # a step starts a drop-out
    dropout_max_steps: int = 5  # drop-outs last 1..this many steps
    occlusion: bool = True
    sensor_xy: Optional[np.ndarray] = None  # default: a corner of the intersection


def sensor_position(scene: Scene) -> np.ndarray:
    if scene.map is not None:
        r = 0.5 * scene.map.diameter
        return scene.map.center + np.array([r, r], dtype=np.float32) / np.sqrt(2.0)
    xy = scene.states[..., :2][scene.valid]
    return xy.mean(axis=0) if len(xy) else np.zeros(2, dtype=np.float32)


def occluded(scene: Scene, sensor: np.ndarray) -> np.ndarray:
    """[N, T] True where a bus or truck hides the agent's centre from the sensor."""
    n, t = scene.valid.shape
    hidden = np.zeros((n, t), dtype=bool)
    large = np.flatnonzero(np.isin(scene.agent_types, (AGENT_BUS, AGENT_TRUCK)))
    if len(large) == 0:
        return hidden
    rel = scene.states[..., :2] - sensor  # [N, T, 2]
    bearing = np.arctan2(rel[..., 1], rel[..., 0])
    dist = np.linalg.norm(rel, axis=-1)
    corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=np.float32) * 0.5
    for o in large:
        st = scene.states[o]  # [T, 7]
        c, s = np.cos(st[:, STATE_HEADING]), np.sin(st[:, STATE_HEADING])
        dx = corners[:, 0][None] * st[:, STATE_LENGTH][:, None]  # [T, 4]
        dy = corners[:, 1][None] * st[:, STATE_WIDTH][:, None]
        cx = st[:, STATE_X][:, None] + c[:, None] * dx - s[:, None] * dy - sensor[0]
        cy = st[:, STATE_Y][:, None] + s[:, None] * dx + c[:, None] * dy - sensor[1]
        centre_bearing = np.arctan2(st[:, STATE_Y] - sensor[1], st[:, STATE_X] - sensor[0])
        rel_corner = np.angle(np.exp(1j * (np.arctan2(cy, cx) - centre_bearing[:, None])))
        lo, hi = rel_corner.min(axis=1), rel_corner.max(axis=1)  # [T]
        near = np.hypot(cx, cy).min(axis=1)
        rel_agent = np.angle(np.exp(1j * (bearing - centre_bearing[None])))  # [N, T]
        behind = (rel_agent > lo[None]) & (rel_agent < hi[None]) & (dist > near[None] + 0.5)
        behind &= scene.valid[o][None]
        behind[o] = False
        hidden |= behind
    return hidden


def observe(scene: Scene, seed: int, model: ObservationModel = ObservationModel()) -> Scene:
    """A copy of the scene as the roadside sensor sees it, deterministic from seed."""
    rng = np.random.default_rng(seed)
    n, t = scene.valid.shape
    states = scene.states.copy()
    states[..., STATE_X] += rng.normal(0.0, model.position_sigma_m, (n, t)).astype(np.float32)
    states[..., STATE_Y] += rng.normal(0.0, model.position_sigma_m, (n, t)).astype(np.float32)
    heading = states[..., STATE_HEADING] + rng.normal(0.0, model.heading_sigma_rad, (n, t))
    states[..., STATE_HEADING] = np.angle(np.exp(1j * heading)).astype(np.float32)
    states[..., STATE_VX] += rng.normal(0.0, model.velocity_sigma_mps, (n, t)).astype(np.float32)
    states[..., STATE_VY] += rng.normal(0.0, model.velocity_sigma_mps, (n, t)).astype(np.float32)
    seen = scene.valid.copy()
    starts = rng.random((n, t)) < model.dropout_prob
    lengths = rng.integers(1, model.dropout_max_steps + 1, (n, t))
    for a, k in zip(*np.nonzero(starts)):
        seen[a, k:k + lengths[a, k]] = False
    if model.occlusion:
        sensor = model.sensor_xy if model.sensor_xy is not None else sensor_position(scene)
        seen &= ~occluded(scene, np.asarray(sensor, dtype=np.float32))
    states[~seen] = 0.0
    return replace(scene, scene_id=f"{scene.scene_id}~observed", states=states, valid=seen)
