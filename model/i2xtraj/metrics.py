"""Marginal and joint displacement metrics with HPNet's semantics (numpy).

Marginal, per scored agent: the mode with the smallest final error is chosen;
minFDE is that error, minADE that mode's mean error, a miss is minFDE > 2 m.
Joint, per scene: the mode k minimising the mean over the scene's scored
agents of the final error is chosen (one k for all agents); minJointFDE is that
mean, minJointADE the mean ADE of the same k. minJointMR is the paper's (I2XTraj,
as in the joint-prediction challenges): the scene is a miss when its minJointFDE
exceeds 2 m. minJointMR_any_agent is the stricter variant this package reported
before: a miss when any scored agent misses by more than 2 m in that k.
"""
from __future__ import annotations

from typing import Dict, Iterable, List

import numpy as np

MISS_M = 2.0


def displacement(pred: np.ndarray, gt: np.ndarray, step_mask: np.ndarray | None = None):
    """pred [N, K, T, 2], gt [N, T, 2] -> ade [N, K], fde [N, K] (metres).

    With step_mask [N, T], ADE averages the valid steps and FDE is taken at the
    last valid step.
    """
    err = np.linalg.norm(pred - gt[:, None], axis=-1)  # [N, K, T]
    if step_mask is None:
        return err.mean(axis=-1), err[..., -1]
    m = step_mask.astype(bool)
    cnt = np.maximum(m.sum(axis=-1), 1)
    ade = (err * m[:, None]).sum(axis=-1) / cnt[:, None]
    last = np.where(m.any(axis=-1), m.shape[1] - 1 - np.argmax(m[:, ::-1], axis=-1), 0)
    fde = np.take_along_axis(err, last[:, None, None].repeat(err.shape[1], 1), axis=-1)[..., 0]
    return ade, fde


def marginal(ade: np.ndarray, fde: np.ndarray) -> Dict[str, np.ndarray]:
    """Per agent: minADE, minFDE, miss (mode chosen by final error)."""
    best = np.argmin(fde, axis=1)
    rows = np.arange(fde.shape[0])
    return {"minADE": ade[rows, best], "minFDE": fde[rows, best], "MR": (fde[rows, best] > MISS_M).astype(float)}


def joint(ade: np.ndarray, fde: np.ndarray) -> Dict[str, float]:
    """One scene's scored agents: minJointADE, minJointFDE, minJointMR (paper), minJointMR_any_agent."""
    mean_fde = fde.mean(axis=0)
    k = int(np.argmin(mean_fde))
    return {
        "minJointADE": float(ade[:, k].mean()),
        "minJointFDE": float(mean_fde[k]),
        "minJointMR": float(mean_fde[k] > MISS_M),
        "minJointMR_any_agent": float(np.any(fde[:, k] > MISS_M)),
    }


class Accumulator:
    """Sums per-agent marginal and per-scene joint metrics, optionally by group."""

    def __init__(self):
        self.agent: Dict[str, List[float]] = {"minADE": [], "minFDE": [], "MR": []}
        self.scene: Dict[str, List[float]] = {"minJointADE": [], "minJointFDE": [], "minJointMR": [],
                                              "minJointMR_any_agent": []}

    def add_scene(self, pred, gt, scored: np.ndarray, step_mask=None) -> None:
        scored = scored.astype(bool)
        if not scored.any():
            return
        sm = None if step_mask is None else step_mask[scored]
        ade, fde = displacement(pred[scored], gt[scored], sm)
        for k, v in marginal(ade, fde).items():
            self.agent[k].extend(v.tolist())
        for k, v in joint(ade, fde).items():
            self.scene[k].append(v)

    def add_agents(self, pred, gt, step_mask=None) -> None:
        """Marginal metrics only (for agent subsets such as signal situations)."""
        if pred.shape[0] == 0:
            return
        ade, fde = displacement(pred, gt, step_mask)
        for k, v in marginal(ade, fde).items():
            self.agent[k].extend(v.tolist())

    def result(self) -> Dict[str, float]:
        out = {k: float(np.mean(v)) if v else float("nan") for k, v in self.agent.items()}
        out.update({k: float(np.mean(v)) if v else float("nan") for k, v in self.scene.items()})
        out["agents"] = len(self.agent["minFDE"])
        out["scenes"] = len(self.scene["minJointFDE"])
        return out


def merge(results: Iterable[Dict[str, float]]) -> Dict[str, float]:
    """Weighted mean of several result dicts (by agents, joint by scenes)."""
    results = list(results)
    out: Dict[str, float] = {}
    for key, weight in [("minADE", "agents"), ("minFDE", "agents"), ("MR", "agents"),
                        ("minJointADE", "scenes"), ("minJointFDE", "scenes"), ("minJointMR", "scenes"),
                        ("minJointMR_any_agent", "scenes")]:
        w = np.array([r[weight] for r in results], float)
        v = np.array([r.get(key, float("nan")) for r in results], float)
        ok = w > 0
        out[key] = float((v[ok] * w[ok]).sum() / w[ok].sum()) if ok.any() else float("nan")
    out["agents"] = int(sum(r["agents"] for r in results))
    out["scenes"] = int(sum(r["scenes"] for r in results))
    return out
