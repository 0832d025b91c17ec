"""Training losses: (1 + L_offmap) * L_reg + L_cls + L_red.

L_reg: Huber on the best joint scene (one mode for all scored agents of a scene)
plus Huber on each agent's own mode (its ground-truth maneuver interval with
DSA, else its best mode); L_cls: cross-entropy of P_k on that same mode;
L_offmap: mean distance (metres) of predicted points outside the drivable area,
read from a rasterised distance field of the map's lanes.
L_red (weight 0 unless asked for): how far each mode's point is past a stop line
at the step it crosses it while that head is red (the recording's own future
colours), over the agents whose ground truth does not cross red: physics.py's
red-crossing rule made a hinge, so a mode learns to stop at the line instead.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List

import numpy as np
import torch
from scipy import ndimage

from . import scene_types as st
from .config import mode_bounds


@dataclass
class DrivableRaster:
    """Distance (m) to the drivable area (lanes widened by half_width_m) on a grid."""

    origin: np.ndarray  # [2] map-frame position of cell (0, 0)
    resolution_m: float
    distance: np.ndarray  # [H, W] float32, rows along y

    @staticmethod
    def from_map(m: st.MapData, resolution_m: float = 0.5, half_width_m: float = 2.0,
                 margin_m: float = 20.0) -> "DrivableRaster":
        pts = [np.asarray(l.centerline, np.float64) for l in m.lanes.values() if len(l.centerline)]
        allp = np.concatenate(pts)
        lo = allp.min(axis=0) - margin_m
        hi = allp.max(axis=0) + margin_m
        w, h = (np.ceil((hi - lo) / resolution_m).astype(int) + 1)
        inside = np.zeros((h, w), bool)
        r = int(math.ceil(half_width_m / resolution_m))
        yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
        disk = (xx * xx + yy * yy) * resolution_m**2 <= half_width_m**2
        for p in pts:
            # Densify to half a cell so the widened polyline has no gaps.
            seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
            cum = np.concatenate([[0.0], np.cumsum(seg)])
            at = np.arange(0.0, cum[-1] + 1e-9, resolution_m / 2) if cum[-1] > 0 else np.zeros(1)
            dense = np.stack([np.interp(at, cum, p[:, 0]), np.interp(at, cum, p[:, 1])], axis=1)
            cells = np.round((dense - lo) / resolution_m).astype(int)
            for cx, cy in np.unique(cells, axis=0):
                y0, y1, x0, x1 = cy - r, cy + r + 1, cx - r, cx + r + 1
                if y0 < 0 or x0 < 0 or y1 > h or x1 > w:
                    continue
                inside[y0:y1, x0:x1] |= disk
        dist = ndimage.distance_transform_edt(~inside) * resolution_m
        return DrivableRaster(lo.astype(np.float32), resolution_m, dist.astype(np.float32))

    def sample(self, xy: torch.Tensor) -> torch.Tensor:
        """Bilinear distance at map-frame points [..., 2]; outside the grid: the border value."""
        h, w = self.distance.shape
        grid = torch.from_numpy(self.distance)[None, None]
        u = (xy[..., 0] - float(self.origin[0])) / self.resolution_m
        v = (xy[..., 1] - float(self.origin[1])) / self.resolution_m
        gx = 2.0 * u / max(w - 1, 1) - 1.0
        gy = 2.0 * v / max(h - 1, 1) - 1.0
        g = torch.stack([gx, gy], dim=-1).reshape(1, 1, -1, 2)
        out = torch.nn.functional.grid_sample(grid, g, mode="bilinear", padding_mode="border", align_corners=True)
        return out.reshape(xy.shape[:-1])


def interval_of(displacement_m: torch.Tensor, diameter_m: torch.Tensor, k: int) -> torch.Tensor:
    """Maneuver interval index of each endpoint displacement (per-agent diameter)."""
    out = torch.zeros_like(displacement_m, dtype=torch.long)
    for i in range(displacement_m.shape[0]):
        edges = [lo for lo, _ in mode_bounds(float(diameter_m[i]), k)]
        out[i] = int(np.searchsorted(np.asarray(edges[1:]), float(displacement_m[i]), side="right"))
    return out


def huber_per_mode(traj: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """traj [N, K, T, 2], target [N, T, 2], mask [N, T] -> mean Huber per agent and mode [N, K]."""
    h = torch.nn.functional.smooth_l1_loss(traj, target.unsqueeze(1).expand_as(traj), reduction="none").sum(-1)
    m = mask.unsqueeze(1)
    return (h * m).sum(-1) / m.sum(-1).clamp(min=1.0)


def to_map_frame(traj_local: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    c, s = pose[:, 2, None, None], pose[:, 3, None, None]
    lx, ly = traj_local[..., 0], traj_local[..., 1]
    return torch.stack([pose[:, 0, None, None] + c * lx - s * ly, pose[:, 1, None, None] + s * lx + c * ly], -1)


def red_line_overshoot(world: torch.Tensor, start: torch.Tensor, position: torch.Tensor, heading: torch.Tensor,
                       red: torch.Tensor, half_width_m: float = 1.5) -> torch.Tensor:
    """[n, K] metres past a stop line, summed over the steps from a red crossing of that line
    while it stays red, and over heads. world [n, K, T, 2] map-frame points, start [n, 2] the
    present positions, position [L, 2] and heading [L] the stop lines (direction of travel),
    red [T, L] bool. The crossing rule is physics.red_crossings' (> 0 exactly where it says
    True); which steps count is not differentiated, how far past the line they are is."""
    n, k = world.shape[:2]
    p = torch.cat([start[:, None, None, :].expand(n, k, 1, 2), world], dim=2)  # [n, K, T+1, 2]
    u = torch.stack([torch.cos(heading), torch.sin(heading)], dim=-1)  # [L, 2]
    rel = p[..., None, :] - position  # [n, K, T+1, L, 2]
    along = (rel * u).sum(-1)
    across = (rel[..., 0] * u[:, 1] - rel[..., 1] * u[:, 0]).abs()
    before, after = along[:, :, :-1], along[:, :, 1:]
    with torch.no_grad():
        crossed = (before < 0) & (after >= 0)
        frac = torch.where(crossed, -before / (after - before).clamp(min=1e-9), torch.zeros_like(before))
        lateral = across[:, :, :-1] + frac * (across[:, :, 1:] - across[:, :, :-1])
        red_t = red[None, None, : after.shape[2]]
        hit = crossed & (lateral <= half_width_m) & red_t
        since = (hit.cumsum(dim=2) > 0) & red_t  # from the red crossing while the head stays red
    return (after.clamp(min=0.0) * since).sum(dim=(2, 3)) + 1e-6 * hit.sum(dim=(2, 3))


def red_line_loss(world: torch.Tensor, gt_world: torch.Tensor, start: torch.Tensor, scene: torch.Tensor,
                  stops: list) -> torch.Tensor:
    """Mean red-line overshoot over the modes of the agents whose ground truth crosses no red
    line. world [n, K, T, 2] and gt_world [n, T, 2] map frame, start [n, 2], scene [n] the
    batch scene of each agent, stops[s] that scene's physics.StopLines or None."""
    n_scenes = len(stops)
    total, count = world.new_zeros(()), 0
    for s_idx in range(n_scenes):
        sel = scene == s_idx
        lines = stops[s_idx]
        if lines is None or not bool(sel.any()) or lines.position.shape[0] == 0:
            continue
        pos = torch.as_tensor(lines.position, dtype=world.dtype)
        head = torch.as_tensor(lines.heading, dtype=world.dtype)
        red = torch.as_tensor(lines.red, dtype=torch.bool)
        with torch.no_grad():
            clean = red_line_overshoot(gt_world[sel][:, None], start[sel], pos, head, red)[:, 0] == 0
        if bool(clean.any()):
            over = red_line_overshoot(world[sel][clean], start[sel][clean], pos, head, red)
            total = total + over.sum()
            count += over.numel()
    return total / max(count, 1)


def total_loss(traj, logits, batch: Dict[str, torch.Tensor], rasters: List[DrivableRaster], dsa: bool,
               offmap_weight: float = 1.0, order=None, stops=None, red_weight: float = 0.0) -> Dict[str, torch.Tensor]:
    """The training objective on a disjoint-union batch (see data.collate); order [N, K]:
    the maneuver interval of each mode slot (model forward with_order), None = slot k is interval k;
    stops: per scene of the batch, its physics.StopLines (or None), for L_red with red_weight > 0."""
    scored = batch["target_mask"][:, -1] > 0  # full future known
    if not bool(scored.any()):
        zero = traj.sum() * 0.0
        return {"loss": zero, "reg": zero, "cls": zero, "offmap": zero, "red": zero}
    tr, lo = traj[scored], logits[scored]
    tgt, tm = batch["target_local"][scored], batch["target_mask"][scored]
    scene = batch["batch_scene"][scored]
    n_scenes = int(batch["batch_scene"].max()) + 1
    per_mode = huber_per_mode(tr, tgt, tm)  # [n, K]

    members = torch.nn.functional.one_hot(scene, n_scenes).float().t()  # [S, n]
    counts = members.sum(1, keepdim=True)
    has = counts[:, 0] > 0
    joint = (members @ per_mode)[has] / counts[has]  # [S', K]
    l_joint = joint.min(dim=1).values.mean()

    if dsa:
        disp = tgt[:, -1].norm(dim=-1)
        own = interval_of(disp.detach(), batch["scene_diameter"][scene], traj.shape[1])
        if order is not None:  # the slot holding the agent's own interval
            own = (order[scored] == own[:, None]).float().argmax(dim=1)
    else:
        fde = (tr[:, :, -1] - tgt[:, None, -1]).norm(dim=-1)
        own = fde.argmin(dim=1).detach()
    l_own = per_mode.gather(1, own[:, None]).mean()
    l_reg = l_joint + l_own
    l_cls = torch.nn.functional.cross_entropy(lo, own)

    offmap = traj.new_zeros(())
    if offmap_weight > 0 and rasters and all(r is not None for r in rasters):
        world = to_map_frame(tr, batch["agent_pose"][scored])  # [n, K, T, 2]
        parts = []
        for s_idx in range(n_scenes):
            sel = scene == s_idx
            if bool(sel.any()):
                parts.append(rasters[s_idx].sample(world[sel]).mean())
        offmap = torch.stack(parts).mean() * offmap_weight
    red = traj.new_zeros(())
    if red_weight > 0 and stops:
        pose = batch["agent_pose"][scored]
        red = red_line_loss(to_map_frame(tr, pose), to_map_frame(tgt[:, None], pose)[:, 0], pose[:, :2], scene,
                            stops) * red_weight
    loss = (1.0 + offmap) * l_reg + l_cls + red
    return {"loss": loss, "reg": l_reg.detach(), "cls": l_cls.detach(), "offmap": offmap.detach(),
            "red": red.detach()}
