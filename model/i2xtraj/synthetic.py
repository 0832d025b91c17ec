"""Hand-made scenes for tests: a four-arm signalized cross with kinematic traffic.

Not training data for the committed model (that is SUMO's); small, exact and
fast, so the tests know every value they feed in.
"""
from __future__ import annotations

import math

import numpy as np

from . import scene_types as st


def cross_map(arm_m: float = 60.0, half_width_m: float = 8.0) -> st.MapData:
    """Straight through-lanes on four arms plus their intersection connectors."""
    lanes = {}
    for i, ang in enumerate([0.0, math.pi / 2, math.pi, 3 * math.pi / 2]):
        d = np.array([math.cos(ang), math.sin(ang)])
        n = np.array([-d[1], d[0]])
        off = -1.75 * n  # drive on the right
        start = -arm_m * d + off
        stop = -half_width_m * d + off
        exit_start = half_width_m * d + off
        end = arm_m * d + off
        approach = np.linspace(start, stop, int(np.linalg.norm(stop - start)) + 1)
        conn = np.linspace(stop, exit_start, int(2 * half_width_m) + 1)
        leave = np.linspace(exit_start, end, int(np.linalg.norm(end - exit_start)) + 1)
        lanes[f"a{i}"] = st.Lane(f"a{i}", approach.astype(np.float32), st.MOVE_STRAIGHT, False, True,
                                 successors=[f"c{i}"])
        lanes[f"c{i}"] = st.Lane(f"c{i}", conn.astype(np.float32), st.MOVE_STRAIGHT, True, True,
                                 predecessors=[f"a{i}"], successors=[f"e{i}"], signal_group=i % 2 + 1)
        lanes[f"e{i}"] = st.Lane(f"e{i}", leave.astype(np.float32), st.MOVE_STRAIGHT, False, False,
                                 predecessors=[f"c{i}"])
    return st.MapData(lanes=lanes, center=np.zeros(2, np.float32), diameter=2 * half_width_m)


def cross_scene(seed: int = 0, agents_per_arm: int = 3, history: int = 50, future: int = 50,
                cycle_s: float = 30.0, scene_id: str = "") -> st.Scene:
    """Vehicles drive the through-lanes; arms 0/2 get green first, each phase cycle_s/2 long."""
    rng = np.random.default_rng(seed)
    m = cross_map()
    dt = 0.1
    T = history + future
    t = np.arange(T) * dt
    phase0 = rng.uniform(0, cycle_s)
    agents = []
    for arm in range(4):
        ang = arm * math.pi / 2
        d = np.array([math.cos(ang), math.sin(ang)])
        n = np.array([-d[1], d[0]])
        for j in range(agents_per_arm):
            s0 = -55.0 + 14.0 * j + rng.uniform(-2, 2)
            v = rng.uniform(4.0, 12.0)
            s = s0 + v * t
            xy = s[:, None] * d[None, :] - 1.75 * n[None, :]
            agents.append((xy, np.full(T, ang), np.tile(v * d, (T, 1))))
    N = len(agents)
    states = np.zeros((N, T, st.STATE_DIM), np.float32)
    valid = np.ones((N, T), bool)
    for i, (xy, h, v) in enumerate(agents):
        states[i, :, 0:2] = xy
        states[i, :, st.STATE_HEADING] = h
        states[i, :, st.STATE_VX:st.STATE_VY + 1] = v
        states[i, :, st.STATE_LENGTH] = 4.5
        states[i, :, st.STATE_WIDTH] = 1.8
        valid[i] = np.all(np.abs(xy) < 80.0, axis=1)
    positions = np.array([m.lanes[f"a{i}"].centerline[-1] for i in range(4)], np.float32)
    colors = np.zeros((T, 4, 3), np.int8)
    remaining = np.zeros((T, 4, 3), np.float32)
    half = cycle_s / 2
    for k in range(T):
        tau = (t[k] + phase0) % cycle_s
        for l in range(4):
            green_first = l % 2 == 0
            in_first = tau < half
            is_green = in_first == green_first
            left = (half - tau) if in_first else (cycle_s - tau)
            if is_green:
                colors[k, l] = [st.LIGHT_GREEN, st.LIGHT_YELLOW, st.LIGHT_RED]
                remaining[k, l] = [left, 3.0, half]
            else:
                colors[k, l] = [st.LIGHT_RED, st.LIGHT_GREEN, st.LIGHT_YELLOW]
                remaining[k, l] = [left, half - 3.0, 3.0]
    scene = st.Scene(
        scene_id=scene_id or f"cross-{seed}",
        intersection_id="synthetic-cross",
        geometry="synthetic",
        dt=dt,
        timestamps=t.astype(np.float64),
        agent_ids=np.arange(100, 100 + N, dtype=np.int64)[rng.permutation(N)],
        agent_types=np.zeros(N, np.int8),
        states=states,
        valid=valid,
        light_positions=positions,
        light_directions=np.full(4, st.MOVE_STRAIGHT, np.int8),
        light_lane_ids=[f"a{i}" for i in range(4)],
        light_colors=colors,
        light_remaining=remaining,
        map=m,
        history_steps=history,
        future_steps=future,
    )
    scene.validate()
    return scene
