"""Training-time scene augmentation: rotate, mirror or scale the whole scene, then preprocess it
exactly as an unaugmented scene (preprocess.py), so every input stays consistent by construction.

What each one changes, given the model's frame (preprocess.py: every agent feature is relative to
the agent's own heading, every position and heading enters only as a polar edge in the query's
frame, targets are in the agent's frame):
- rotate: nothing the network sees (headings rotate with the scene, also the loader's 0 of a
  pedestrian that has not walked yet), only the axis-aligned drivable raster of the off-map loss
  and float rounding. The model is already rotation-invariant (augment_test.py shows the inputs
  and targets stay equal to 1e-5); the option is there to show that, it adds no data.
- mirror: reflection about the x axis: y, heading, v_y change sign, lanes keep their driving order
  and swap left/right turns and neighbours. Every sin feature and the target's lateral coordinate
  flip, so this is new data (a left-handed copy of the scene).
- scale: positions about the map centre, velocities and the map's diameter times s (time is not
  scaled, so speeds scale by s); agent sizes are kept. New data: other walking speeds.

A sample's scene is transformed anew each time it is drawn; the map stage and raster of each
(intersection, angle bin, mirror, scale bin) are built once and cached (36 ms + 39 ms on SinD).
"""
from __future__ import annotations

import dataclasses
import math
import random
from typing import Dict, Sequence, Tuple

import numpy as np

from . import preprocess as pp
from . import scene_types as st
from .config import Geometry, Sizes
from .losses import DrivableRaster

AUGMENTATIONS = ("rotate", "mirror", "scale")
ANGLE_BINS = 36  # rotations in steps of 10 degrees (a cached map stage per bin)
SCALE_BINS = 5  # scales evenly over [1 - range, 1 + range]


def parse_augment(text: str) -> Tuple[str, ...]:
    """"rotate,mirror" -> ("rotate", "mirror"); "" or "none" -> (); an unknown name is an error."""
    if not text or text == "none":
        return ()
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in AUGMENTATIONS]
    if unknown:
        raise ValueError(f"--augment {text!r}: unknown augmentation {', '.join(unknown)}; "
                         f"expected a comma-separated subset of {', '.join(AUGMENTATIONS)}")
    return tuple(dict.fromkeys(names))


def _swap_turn(turn: int) -> int:
    return {st.MOVE_LEFT: st.MOVE_RIGHT, st.MOVE_RIGHT: st.MOVE_LEFT}.get(int(turn), int(turn))


def _transform_points(xy: np.ndarray, angle: float, mirror: bool, scale: float, pivot: np.ndarray) -> np.ndarray:
    """p' = pivot + scale * R(angle) * M * (p - pivot), M = diag(1, -1) if mirror; float64 inside."""
    p = np.asarray(xy, np.float64) - pivot
    if mirror:
        p = p * np.array([1.0, -1.0])
    c, s = math.cos(angle), math.sin(angle)
    out = np.stack([c * p[..., 0] - s * p[..., 1], s * p[..., 0] + c * p[..., 1]], axis=-1)
    return out * scale + pivot


def _transform_vectors(v: np.ndarray, angle: float, mirror: bool, scale: float) -> np.ndarray:
    return _transform_points(v, angle, mirror, scale, np.zeros(2))


def transform_scene(scene: st.Scene, angle: float = 0.0, mirror: bool = False, scale: float = 1.0) -> st.Scene:
    """A copy of the scene rotated by `angle` (radians, counter-clockwise), mirrored about the x
    axis first if `mirror`, and scaled by `scale`, all about the map centre (the origin without a
    map). Agents, velocities (also the recording's own), headings, signal heads and the map move
    together; NaN head positions stay NaN."""
    pivot = np.asarray(scene.map.center, np.float64) if scene.map is not None else np.zeros(2)
    states = scene.states.astype(np.float64).copy()
    states[..., st.STATE_X:st.STATE_Y + 1] = _transform_points(states[..., :2], angle, mirror, scale, pivot)
    states[..., st.STATE_VX:st.STATE_VY + 1] = _transform_vectors(states[..., 3:5], angle, mirror, scale)
    head = states[..., st.STATE_HEADING]
    head = (-head if mirror else head) + angle
    states[..., st.STATE_HEADING] = np.arctan2(np.sin(head), np.cos(head))
    recorded = None
    if scene.recorded_velocity is not None:
        recorded = _transform_vectors(scene.recorded_velocity, angle, mirror, scale).astype(np.float32)
    lights = _transform_points(scene.light_positions, angle, mirror, scale, pivot).astype(np.float32)
    new_map = None
    if scene.map is not None:
        lanes: Dict[str, st.Lane] = {}
        for lid, lane in scene.map.lanes.items():
            left, right = (lane.r_neighbor_id, lane.l_neighbor_id) if mirror else (lane.l_neighbor_id, lane.r_neighbor_id)
            lanes[lid] = dataclasses.replace(
                lane, centerline=_transform_points(lane.centerline, angle, mirror, scale, pivot).astype(np.float32),
                turn_direction=_swap_turn(lane.turn_direction) if mirror else lane.turn_direction,
                predecessors=list(lane.predecessors), successors=list(lane.successors),
                l_neighbor_id=left, r_neighbor_id=right)
        new_map = st.MapData(lanes, np.asarray(scene.map.center, np.float32).copy(), float(scene.map.diameter) * scale)
    return dataclasses.replace(scene, states=states.astype(np.float32), recorded_velocity=recorded,
                               light_positions=lights, map=new_map)


class Augmenter:
    """Draws one transform per sample and rebuilds its frame; maps cached per transform bin."""

    def __init__(self, names: Sequence[str], sizes: Sizes, geo: Geometry,
                 scale_range: float = 0.1, rasters: bool = True):
        self.names = tuple(names)
        self.sizes, self.geo, self.rasters = sizes, geo, rasters
        self.scale_range = float(scale_range)
        if not 0.0 <= self.scale_range < 1.0:
            raise ValueError(f"--augment-scale-range {scale_range}: expected a value in [0, 1)")
        self._maps: Dict[tuple, tuple] = {}

    def draw(self, key: tuple) -> Tuple[int, bool, int]:
        """(angle bin, mirror, scale bin), a function of `key` alone (so a resumed run draws the
        same); uniform bins, mirror with probability 1/2; the identity is (0, False, SCALE_BINS // 2)."""
        rng = random.Random(repr(key))
        a = rng.randrange(ANGLE_BINS) if "rotate" in self.names else 0
        m = rng.random() < 0.5 if "mirror" in self.names else False
        s = rng.randrange(SCALE_BINS) if "scale" in self.names else SCALE_BINS // 2
        return a, m, s

    def scale_of(self, s_bin: int) -> float:
        return 1.0 - self.scale_range + 2.0 * self.scale_range * s_bin / (SCALE_BINS - 1)

    def apply(self, smp, draw: Tuple[int, bool, int]):
        """The sample with its scene transformed by `draw` and its frame rebuilt (a new data.Sample)."""
        from .data import Sample
        a_bin, mirror, s_bin = draw
        if (a_bin, mirror, s_bin) == (0, False, SCALE_BINS // 2):
            return smp
        angle = 2.0 * math.pi * a_bin / ANGLE_BINS
        scene = transform_scene(smp.scene, angle, mirror, self.scale_of(s_bin))
        key = (smp.scene.intersection_id, a_bin, mirror, s_bin)
        if key not in self._maps:
            map_t = pp.build_map(scene, self.sizes, self.geo)
            raster = None
            if self.rasters and scene.map is not None and scene.map.lanes:
                raster = DrivableRaster.from_map(scene.map)
            self._maps[key] = (map_t, raster)
        map_t, raster = self._maps[key]
        n = smp.frame["agent_feat"].shape[0]
        frame = pp.build_frame(scene, map_t, self.sizes, self.geo, now=smp.now, n_max=n)
        return Sample(scene, smp.now, map_t, frame, raster)
