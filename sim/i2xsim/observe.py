"""Observation mode: makes exact simulator tracks look like roadside perception.

An RSU sensor at one corner of the intersection sees each agent with Gaussian
position noise (default sigma 0.2 m per axis), heading noise, velocity noise,
random drop-outs (single steps and short bursts), and not at all while a bus or
truck stands between the sensor and the agent: the sensor sits on a pole
(default 6 m), so a large vehicle of height h hides what lies in its angular
sector from its nearest corner out to where the sight line over its roof
reaches the agent's height again. The ground truth stays untouched.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from .v2xseq import HEIGHT_OF_TYPE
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
    sensor_height_m: float = 6.0


def sensor_position(scene: Scene) -> np.ndarray:
    if scene.map is not None:
        r = 0.5 * scene.map.diameter
        return scene.map.center + np.array([r, r], dtype=np.float32) / np.sqrt(2.0)
    xy = scene.states[..., :2][scene.valid]
    return xy.mean(axis=0) if len(xy) else np.zeros(2, dtype=np.float32)


def occluded(scene: Scene, sensor: np.ndarray, sensor_height_m: float = 6.0) -> np.ndarray:
    """[N, T] True where a bus or truck hides the agent's centre from the sensor."""
    n, t = scene.valid.shape
    hidden = np.zeros((n, t), dtype=bool)
    large = np.flatnonzero(np.isin(scene.agent_types, (AGENT_BUS, AGENT_TRUCK)))
    if len(large) == 0:
        return hidden
    rel = (scene.states[..., :2] - sensor).astype(np.float64)  # [N, T, 2]
    dist = np.linalg.norm(rel, axis=-1)
    direction = rel / np.maximum(dist, 1e-9)[..., None]
    height = np.asarray(HEIGHT_OF_TYPE, dtype=np.float64)[scene.agent_types][:, None]  # [N, 1]
    for o in large:
        st = scene.states[o].astype(np.float64)  # [T, 7]
        c, s = np.cos(st[:, STATE_HEADING]), np.sin(st[:, STATE_HEADING])
        # Sight lines in the occluder's frame (x along its length), slab test.
        px, py = sensor[0] - st[:, STATE_X], sensor[1] - st[:, STATE_Y]
        origin = np.stack([c * px + s * py, -s * px + c * py], axis=-1)[None]  # [1, T, 2]
        ray = np.stack([c[None] * direction[..., 0] + s[None] * direction[..., 1],
                        -s[None] * direction[..., 0] + c[None] * direction[..., 1]], axis=-1)
        half = np.stack([st[:, STATE_LENGTH], st[:, STATE_WIDTH]], axis=-1)[None] / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-half - origin) / ray, (half - origin) / ray
        enter = np.nanmax(np.minimum(t1, t2), axis=-1)  # [N, T] distance to the near face
        leave = np.nanmin(np.maximum(t1, t2), axis=-1)
        hits = (enter <= leave) & (leave > 0) & (enter > 0)
        # The sight line over the roof (height h_o at distance `enter`) comes down
        # to the agent's height h at enter * (H - h) / (H - h_o).
        h_o = HEIGHT_OF_TYPE[scene.agent_types[o]]
        if h_o >= sensor_height_m:
            shadow_end = np.full((n, t), np.inf)
        else:
            shadow_end = enter * np.maximum(sensor_height_m - height, 0.0) / (sensor_height_m - h_o)
        behind = hits & (dist > leave) & (dist < shadow_end) & scene.valid[o][None]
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
        seen &= ~occluded(scene, np.asarray(sensor, dtype=np.float32), model.sensor_height_m)
    states[~seen] = 0.0
    return replace(scene, scene_id=f"{scene.scene_id}~observed", states=states, valid=seen)
