"""Resident memory of `i2x-rsu replay` on the demo recording (issue 14): the
run's own count (`memory` in --stats-json, from /proc/self/status, the same
numbers `/usr/bin/time -v` reports) within the issue's target, and the
anonymous part (heap, arenas) within the model's arena plus a fixed allowance,
so that memory growing with the recording's length (one fixed-capacity frame
per timestamp was 13.5 MB of the 60 s demo) fails here.
"""
import json
import os
import subprocess

RSU = os.environ["I2X_RSU"]
SOURCE = os.environ["I2X_SOURCE_DIR"]
RECORDING = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")
# Issue 14: at least 15 MB below the 43 MB of the separate arenas per size.
PEAK_LIMIT_KB = 28 * 1024
# Besides the model's arena: track table, scene builder, output buffers for
# N_max agents, payload encoders, the recording and the controller's log
# (about 4 MB measured on the demo).
ANON_ALLOWANCE_KB = 6 * 1024


def replay(tmp_path, *extra):
    stats = tmp_path / "stats.json"
    done = subprocess.run(
        [RSU, "replay", "--recording", RECORDING, "--capture", str(tmp_path / "p.cap"),
         "--stats-json", str(stats), "--quiet", *extra],
        capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.load(open(stats)), done.stdout


def test_the_demo_stays_within_the_memory_budget(tmp_path):
    s, stdout = replay(tmp_path)
    m = s["memory"]
    print(m, s["model"]["scratch_bytes"], s["model"]["persistent_bytes"])
    assert m["peak_rss_kb"] >= m["rss_kb"] > 0
    assert m["rss_kb"] >= m["rss_anon_kb"] > 0 and m["rss_file_kb"] > 0
    assert "MB peak resident" in stdout
    arena_kb = (s["model"]["scratch_bytes"] + s["model"]["persistent_bytes"]) // 1024
    assert m["rss_anon_kb"] <= arena_kb + ANON_ALLOWANCE_KB, (m, arena_kb)
    assert m["peak_rss_kb"] <= PEAK_LIMIT_KB, m


def test_without_the_model_the_anonymous_memory_is_the_allowance(tmp_path):
    # Constant velocity only: no arena, so what is left is the rest of the
    # process, the replayed recording included.
    s, _ = replay(tmp_path, "--predictor", "cv")
    assert s["cycles"] == 601 and s["model"] is None
    assert 0 < s["memory"]["rss_anon_kb"] <= ANON_ALLOWANCE_KB, s["memory"]
