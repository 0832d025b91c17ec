"""Scenes -> training samples -> disjoint-union batches.

A sample is one scene at one "now" step, preprocessed exactly as the exporter
and the runtime do (preprocess.py), but padded only to the agents present, so a
batch wastes no compute on padding.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Iterable, List, Optional

import numpy as np
import torch

from . import preprocess as pp
from . import scene_types as st
from .config import Geometry, Sizes
from .losses import DrivableRaster


@dataclass
class Sample:
    scene: st.Scene
    now: int
    map_t: pp.MapTensors
    frame: Dict[str, np.ndarray]
    raster: Optional[DrivableRaster]


def now_steps(scene: st.Scene, sizes: Sizes, stride: int) -> List[int]:
    """History-complete and future-complete "now" steps, the scene's own last one included."""
    last = scene.num_steps - sizes.t_f - 1
    first = sizes.t_h - 1
    if last < first:
        return []
    steps = list(range(last, first - 1, -stride)) if stride > 0 else [last]
    return sorted(steps)


class MapCache:
    """Static map stage and drivable raster once per intersection."""

    def __init__(self, sizes: Sizes, geo: Geometry, rasters: bool = True):
        self.sizes, self.geo, self.rasters = sizes, geo, rasters
        self._maps: Dict[str, pp.MapTensors] = {}
        self._rasters: Dict[str, DrivableRaster] = {}

    def get(self, scene: st.Scene):
        key = scene.intersection_id
        if key not in self._maps:
            self._maps[key] = pp.build_map(scene, self.sizes, self.geo)
            if self.rasters and scene.map is not None and scene.map.lanes:
                self._rasters[key] = DrivableRaster.from_map(scene.map)
        return self._maps[key], self._rasters.get(key)


def make_samples(scenes: Iterable[st.Scene], sizes: Sizes, geo: Geometry, stride: int = 10,
                 cache: Optional[MapCache] = None, progress=None) -> List[Sample]:
    cache = cache or MapCache(sizes, geo)
    out: List[Sample] = []
    for scene in scenes:
        scene.validate()  # names the scene and the bad field
        try:
            map_t, raster = cache.get(scene)
            for now in now_steps(scene, sizes, stride):
                present = int(scene.valid[:, now].sum())
                if present == 0:
                    continue
                n = min(present, sizes.n_max)
                frame = pp.build_frame(scene, map_t, sizes, geo, now=now, n_max=n)
                out.append(Sample(scene, now, map_t, frame, raster))
        except (ValueError, KeyError, IndexError) as err:
            raise ValueError(f"scene {scene.scene_id}: preprocessing failed: {err}") from err
        if progress is not None:
            progress.update(1)
    return out


def collate(samples: List[Sample]) -> Dict[str, torch.Tensor]:
    """Disjoint union: agents and lane segments concatenated, indices offset."""
    parts: Dict[str, List[np.ndarray]] = {}
    agent_off = lane_off = light_off = 0
    scene_of, light_index, diameters = [], [], []
    for s_idx, smp in enumerate(samples):
        f, m = smp.frame, smp.map_t.inputs
        # Padding segments are never referenced by an index; training skips them.
        used = max(smp.map_t.segment_count, 1)
        m = {k: (v[:used] if k.startswith("lane_") else v) for k, v in m.items()}
        n = f["agent_feat"].shape[0]
        n_lanes = m["lane_attr"].shape[0]
        n_lights = f["light_time"].shape[0]
        for key, val in f.items():
            if key == "agent_nbr_index":
                val = val + agent_off
            elif key == "lane_index":
                val = val + lane_off
            elif key == "meta_agents_cut":
                val = val.reshape(1)
            parts.setdefault(key, []).append(val)
        for key, val in m.items():
            if key == "lane_nbr_index":
                val = val + lane_off
            elif key == "mode_bounds":
                val = val[None]
            parts.setdefault(key, []).append(val)
        scene_of.append(np.full((n,), s_idx, np.int64))
        light_index.append(np.broadcast_to(np.arange(n_lights) + light_off, (n, n_lights)))
        diameters.append(smp.map_t.diameter)
        agent_off += n
        lane_off += n_lanes
        light_off += n_lights
    batch = {k: torch.from_numpy(np.concatenate(v)) for k, v in parts.items()}
    batch["batch_scene"] = torch.from_numpy(np.concatenate(scene_of))
    batch["batch_light_index"] = torch.from_numpy(np.ascontiguousarray(np.concatenate(light_index)))
    batch["scene_diameter"] = torch.tensor(diameters, dtype=torch.float32)
    return batch


def graph_inputs(frame: Dict[str, np.ndarray], map_inputs: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """One scene's graph inputs in the card's order."""
    merged = {**map_inputs, **frame}
    return {name: merged[name] for name in pp.GRAPH_INPUTS}
