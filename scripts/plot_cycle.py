#!/usr/bin/env python3
"""Renders one cycle's broadcast joint scenes over the intersection map, the
way the I2XTraj paper draws its qualitative figures: lanes in grey, each agent
at its pose, and the K joint scenes as coloured futures (one colour per scene,
opacity by the scene's probability), with the signal state in the title.

    /usr/bin/python3 scripts/plot_cycle.py --capture build/demo/payloads.cap \
        --map sim/sample/recordings/demo_medium_0_sparse_r0/map.json --cycle 300 --out cycle.png

It reads what a vehicle receives: the payload capture, decoded by i2x-inspect.
"""
import argparse
import json
import os
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLORS = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]
LIGHT = {1: ("RED", "#d62728"), 2: ("YELLOW", "#e0b000"), 3: ("GREEN", "#2ca02c")}


def decode(inspect, capture):
    out = subprocess.run([inspect, "payload", capture], capture_output=True, text=True, check=True)
    records = [json.loads(line) for line in out.stdout.splitlines()]
    return [r for r in records if r.get("status") == "accepted"]


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--capture", required=True, help="payload capture (i2x-rsu --capture)")
    p.add_argument("--map", required=True, help="map JSON of the intersection")
    p.add_argument("--cycle", type=int, default=None, help="cycle to draw (default: the busiest)")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--inspect", default=os.path.join(here, "..", "build/host-release/io/inspect/i2x-inspect"))
    p.add_argument("--radius", type=float, default=70.0, help="half width of the view, metres")
    a = p.parse_args()

    records = decode(a.inspect, a.capture)
    if not records:
        sys.exit(f"{a.capture}: no verified fragments")
    cycles = {}
    for r in records:
        cycles.setdefault(r["cycle"], []).append(r)
    cycle = a.cycle if a.cycle is not None else max(cycles, key=lambda c: sum(len(f["agents"]) for f in cycles[c]))
    if cycle not in cycles:
        sys.exit(f"cycle {cycle} not in the capture (it has {min(cycles)}..{max(cycles)})")
    fragments = cycles[cycle]
    scene_probs = fragments[0]["scene_probabilities"]

    m = json.load(open(a.map))
    cx, cy = m["INTERSECTION"]["center"] if "INTERSECTION" in m else (0.0, 0.0)
    fig, ax = plt.subplots(figsize=(9, 9), dpi=110)
    for lane in m["LANE"].values():
        xs, ys = zip(*lane["centerline"])
        ax.plot(xs, ys, color="#bbbbbb", lw=0.8, zorder=1)
    for f in fragments:
        for agent in f["agents"]:
            for mode in agent["modes"]:
                k = mode["scene"]
                pts = [(agent["x"], agent["y"])] + [tuple(q) for q in mode["points"]]
                xs, ys = zip(*pts)
                alpha = 0.25 + 0.75 * (scene_probs[k] if k < len(scene_probs) else 0.0)
                ax.plot(xs, ys, color=COLORS[k % len(COLORS)], lw=1.4, alpha=min(alpha, 1.0), zorder=2)
            ax.plot(agent["x"], agent["y"], "s", color="black", ms=4, zorder=3)
    groups = fragments[0]["signal"]["groups"]
    by_colour = {}
    for g in groups:
        by_colour.setdefault(LIGHT.get(g["color"], ("UNKNOWN",))[0], []).append(str(g["group_id"]))
    lights = "; ".join(f"{c.lower()} {','.join(ids)}" for c, ids in sorted(by_colour.items())) or "unknown"
    ax.set_title(f"cycle {cycle}: {sum(len(f['agents']) for f in fragments)} agents in "
                 f"{len(fragments)} fragments; scene probabilities "
                 f"{', '.join(f'{p:.2f}' for p in scene_probs)}\nsignal groups {lights}", fontsize=9)
    ax.set_xlim(cx - a.radius, cx + a.radius)
    ax.set_ylim(cy - a.radius, cy + a.radius)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(a.out)
    print(f"{a.out}: cycle {cycle}")


if __name__ == "__main__":
    main()
