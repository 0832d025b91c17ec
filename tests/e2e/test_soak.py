"""The soak (tests/soak/soak.py) bounded for CI: five recorded minutes of the
demo looped through `i2x-rsu replay --loop`, with RSS, payload continuity and
counters checked. The latency-drift limit is report-only here, since CI's
shared cores make per-minute p99 a measure of the neighbours (no timing
asserts in CI); the long command applies it (runtime/README.md, "Soak").
"""
import os
import subprocess

RSU = os.environ["I2X_RSU"]
INSPECT = os.environ["I2X_INSPECT"]
SOURCE = os.environ["I2X_SOURCE_DIR"]


def test_five_recorded_minutes_keep_memory_flat_and_every_cycle_complete(tmp_path):
    done = subprocess.run(
        ["/usr/bin/python3", os.path.join(SOURCE, "tests/soak/soak.py"), "--minutes", "5",
         "--rsu", RSU, "--inspect", INSPECT, "--p99-ratio", "0", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "soak passed" in done.stdout
    assert "0 continuity problems" in done.stdout
    assert (tmp_path / "minutes.jsonl").read_text().count("\n") >= 5
