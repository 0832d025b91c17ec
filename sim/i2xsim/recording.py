"""A recording on disk: one folder with
  tracks.csv           V2X-Seq tracks, 10 Hz
  traffic_lights.csv   V2X-Seq lights, 10 Hz, remaining times from the program
  map.json             lanes, intersection centre and diameter D, crosswalks
  can.log              the controller's CAN traffic (candump), aligned with the tracks
  can_fd.log           optional: the same as CAN FD frames, eight groups per frame
  meta.json            geometry, demand, seed, signal plan, agent counts
  tracks_observed.csv  optional: the tracks as roadside perception sees them (observe.py)
"""
from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Optional

import numpy as np

from . import canlog, mapjson, observe, v2xseq
from .intersections import group_id
from .scene import Scene
from .simulate import Recording

FILES = ("tracks.csv", "traffic_lights.csv", "map.json", "can.log", "meta.json")


def meta_of(rec: Recording) -> dict:
    inter = rec.inter
    sc = rec.scene
    dist = np.linalg.norm(sc.states[:, :, :2] - sc.map.center, axis=2)
    near = ((dist < 100.0) & sc.valid).sum(axis=0)
    return {
        "scene_id": sc.scene_id, "intersection_id": inter.intersection_id,
        "geometry": inter.geometry, "demand": rec.demand, "seed": rec.seed,
        "start_epoch": rec.start_epoch, "duration_s": round((sc.num_steps - 1) * sc.dt, 1),
        "num_steps": sc.num_steps, "num_agents": sc.num_agents,
        "agents_within_100m": {"mean": round(float(near.mean()), 1), "max": int(near.max())},
        "cycle_s": inter.cycle_s, "offset_s": inter.offset_s,
        "lane_width_m": inter.lane_width_m, "speed_limit_mps": inter.speed_mps,
        "arms": [asdict(a) for a in inter.arms], "bypass_right": inter.bypass_right,
        "signal_groups": [{"group_id": group_id(g), "arm": g[0], "kind": g[1]}
                          for g in rec.schedule.groups],
        "phases": [{"duration_s": p.duration,
                    "groups": {str(group_id(g)): s for g, s in p.group_states.items()}}
                   for p in rec.schedule.phases],
        "program_time_of_first_step_s": rec.first_tenths / 10.0,
        "teleports": rec.teleports,
        "extra": inter.extra,
        # Said only where there are some, so older sites' files stay as they were.
        **({"bike_lanes": True} if inter.bike_lanes else {}),
    }


def write(rec: Recording, folder: Path, observed: bool = False, can_fd: bool = False) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    v2xseq.write_tracks(rec.scene, folder / "tracks.csv")
    if observed:
        v2xseq.write_tracks(observe.observe(rec.scene, seed=rec.seed), folder / "tracks_observed.csv")
    v2xseq.write_lights(rec.scene, folder / "traffic_lights.csv")
    mapjson.write(rec.scene.map, folder / "map.json", rec.inter.intersection_id, rec.map_extra)
    frames = canlog.controller_frames(rec.schedule, rec.first_tenths, rec.scene.num_steps,
                                      rec.start_epoch)
    canlog.write(frames, folder / "can.log")
    if can_fd:
        canlog.write(canlog.controller_frames(rec.schedule, rec.first_tenths, rec.scene.num_steps,
                                              rec.start_epoch, fd=True), folder / "can_fd.log")
    (folder / "meta.json").write_text(json.dumps(meta_of(rec), indent=1) + "\n")
    return folder


def load(folder: Path, report: Optional[v2xseq.LoadReport] = None, observed: bool = False) -> Scene:
    """The recording as a Scene; observed=True reads the perception-like tracks."""
    folder = Path(folder)
    meta = json.loads((folder / "meta.json").read_text()) if (folder / "meta.json").exists() else {}
    tracks = folder / ("tracks_observed.csv" if observed else "tracks.csv")
    scene = v2xseq.load_scene(tracks, folder / "traffic_lights.csv",
                              folder / "map.json", report, geometry=meta.get("geometry", "v2x-seq"),
                              scene_id=meta.get("scene_id", folder.name),
                              t0=meta.get("start_epoch"), n_steps=meta.get("num_steps"))
    return scene
