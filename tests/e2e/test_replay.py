"""End to end: the committed recording through `i2x-rsu replay`, its payload
capture decoded by `i2x-inspect payload`, checked against the recording itself.

Run with `--predictor cv` (the model's own end-to-end check is
test_model_replay.py), every cycle is the constant-velocity predictor; so the
decoded points must equal constant-velocity extrapolation of the recorded
tracks, computed here independently, to the payload's resolution.
"""
import csv
import json
import math
import os
import subprocess
from collections import defaultdict

import pytest

RSU = os.environ["I2X_RSU"]
INSPECT = os.environ["I2X_INSPECT"]
SOURCE = os.environ["I2X_SOURCE_DIR"]
RECORDING = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")
MTU = 1200
DT = 0.1
CARD = json.load(open(os.path.join(SOURCE, "models/i2xtraj-rt/model_card.json")))
HISTORY = CARD["sizes"]["T_h"]  # the track table's window
MAX_MISSING = HISTORY - 1  # steps a track survives unobserved: while it has history left
# Half a 0.1 m unit per axis, plus float rounding of the positions.
TOLERANCE_M = 0.05 * math.sqrt(2) + 1e-3


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay")
    capture, stats = out / "payloads.cap", out / "stats.json"
    done = subprocess.run(
        [RSU, "replay", "--recording", RECORDING, "--capture", str(capture),
         "--stats-json", str(stats), "--quiet", "--predictor", "cv"],
        capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = subprocess.run([INSPECT, "payload", str(capture)], capture_output=True, text=True,
                           check=True, timeout=300).stdout.splitlines()
    records = [json.loads(line) for line in lines]
    return {"stdout": done.stdout, "stats": json.load(open(stats)), "records": records[:-1],
            "summary": records[-1]["summary"]}


def recorded_tracks():
    rows = defaultdict(dict)  # timestamp -> id -> row
    with open(os.path.join(RECORDING, "tracks_observed.csv")) as f:
        for r in csv.DictReader(f):
            rows[round(float(r["timestamp"]), 1)][int(r["id"])] = r
    return [rows[t] for t in sorted(rows)]


def test_every_fragment_verifies_and_fits_the_mtu(run):
    assert run["summary"]["rejected"] == 0
    assert not run["summary"]["truncated_tail"]
    assert run["summary"]["records"] == run["stats"]["payload"]["fragments"] > 0
    for r in run["records"]:
        assert r["status"] == "accepted"
        assert r["bytes"] <= MTU


def test_one_complete_cycle_per_recorded_frame(run):
    frames = recorded_tracks()
    by_cycle = defaultdict(list)
    for r in run["records"]:
        by_cycle[r["cycle"]].append(r)
    assert sorted(by_cycle) == list(range(len(frames)))
    for cycle, fragments in by_cycle.items():
        assert sorted(f["fragment_index"] for f in fragments) == list(range(fragments[0]["fragment_count"]))
    assert run["stats"]["cycles"] == len(frames)
    assert "replay summary: %d cycles" % len(frames) in run["stdout"]


def test_signal_state_rides_along(run):
    late = [r for r in run["records"] if r["cycle"] >= 10]
    assert all(not r["signal"]["controller_stale"] for r in late)
    assert all(len(r["signal"]["groups"]) > 0 for r in late)


def test_points_are_constant_velocity_of_the_recorded_tracks(run):
    frames = recorded_tracks()
    last_seen = {}  # id -> (cycle, row)
    agents_by_cycle = defaultdict(dict)
    for r in run["records"]:
        for a in r["agents"]:
            agents_by_cycle[r["cycle"]][a["track_id"]] = a
    checked = 0
    for cycle, frame in enumerate(frames):
        for track_id, row in frame.items():
            last_seen[track_id] = (cycle, row)
        expected_ids = {i for i, (c, _) in last_seen.items() if cycle - c <= MAX_MISSING}
        sent = agents_by_cycle[cycle]
        assert set(sent) == expected_ids, f"cycle {cycle}"
        for track_id, agent in sent.items():
            seen, row = last_seen[track_id]
            x, y = float(row["x"]), float(row["y"])
            vx, vy = float(row["v_x"]), float(row["v_y"])
            if vx == 0.0 and vy == 0.0:
                continue  # finite-difference case: covered by the C++ unit tests
            since = DT * (cycle - seen)
            assert math.hypot(agent["x"] - (x + vx * since), agent["y"] - (y + vy * since)) <= 0.01
            mode = agent["modes"][0]
            assert mode["probability"] == pytest.approx(1.0)
            for j, (px, py) in enumerate(mode["points"]):
                t = DT * (cycle - seen + j + 1)
                assert math.hypot(px - (x + vx * t), py - (y + vy * t)) <= TOLERANCE_M, (
                    f"cycle {cycle} track {track_id} point {j}")
            checked += 1
    assert checked > 1000
