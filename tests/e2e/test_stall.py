"""End to end: the demo recording through `i2x-rsu replay` with the model on
the default board's deadline, and one 150 ms stall.

The deterministic case: `--inject-stall 300:150` makes the model's run of
cycle 300 take 150 ms longer (the test wrapper around the predictor sleeps;
the cycle and the model are the production ones). The real one: the replay
process is stopped once for 150 ms (SIGSTOP, SIGCONT) past cycle 200,
wherever it is then. Either way a stall costs at most 3 model cycles
(the demo target: at least 598 of 601 on the model), the payload stream has
every cycle complete, and the stall is counted and logged.
"""
import json
import os
import signal
import subprocess
import time
from collections import defaultdict

RSU = os.environ["I2X_RSU"]
INSPECT = os.environ["I2X_INSPECT"]
SOURCE = os.environ["I2X_SOURCE_DIR"]
RECORDING = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")
DEMO_CYCLES = 601


def replay(tmp_path, *extra, stop_at_cycle=None):
    capture, stats = tmp_path / "payloads.cap", tmp_path / "stats.json"
    cmd = [RSU, "replay", "--recording", RECORDING, "--board", "host-x86_64",
           "--capture", str(capture), "--stats-json", str(stats), *extra]
    if stop_at_cycle is None:
        cmd.append("--quiet")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    head = ""
    if stop_at_cycle is not None:
        # Off a terminal the progress line comes every 100 cycles: stop the
        # process once it is past that cycle, mid-run (most of a cycle is the model).
        for line in proc.stderr:
            head += line
            if line.startswith("cycle %d/" % stop_at_cycle):
                break
        proc.send_signal(signal.SIGSTOP)
        time.sleep(0.150)
        proc.send_signal(signal.SIGCONT)
    stdout, stderr = proc.communicate(timeout=600)
    stderr = head + stderr
    assert proc.returncode == 0, stderr
    lines = subprocess.run([INSPECT, "payload", str(capture)], capture_output=True, text=True,
                           check=True, timeout=300).stdout.splitlines()
    records = [json.loads(line) for line in lines]
    return {"stdout": stdout, "stderr": stderr, "stats": json.load(open(stats)),
            "records": records[:-1], "summary": records[-1]["summary"]}


def assert_every_cycle_complete(run, cycles):
    assert run["summary"]["rejected"] == 0 and not run["summary"]["truncated_tail"]
    by_cycle = defaultdict(set)
    counts = {}
    for r in run["records"]:
        assert r["status"] == "accepted"
        by_cycle[r["cycle"]].add(r["fragment_index"])
        counts[r["cycle"]] = r["fragment_count"]
    assert sorted(by_cycle) == list(range(cycles))
    for c, got in by_cycle.items():
        assert got == set(range(counts[c])), "cycle %d incomplete" % c


def test_one_injected_150ms_stall_costs_at_most_three_model_cycles(tmp_path):
    run = replay(tmp_path, "--inject-stall", "300:150")
    s = run["stats"]
    assert s["cycles"] == DEMO_CYCLES
    assert s["model_cycles"] >= DEMO_CYCLES - 3, run["stdout"]
    assert s["latency"]["predict"]["max_ms"] >= 150.0  # the stall happened, in the model stage
    assert s["deadline"]["slow_runs"] >= 1
    assert s["deadline"]["stalls"] >= 1
    assert s["deadline"]["slowdowns"] == 0
    assert s["drops"]["deadline_overruns"] >= 1
    assert "a stall: one model run took" in run["stderr"]
    assert "replay summary: %d cycles (%d model," % (DEMO_CYCLES, s["model_cycles"]) in run["stdout"]
    assert_every_cycle_complete(run, DEMO_CYCLES)


def test_stopping_the_replay_once_for_150ms_costs_at_most_three_model_cycles(tmp_path):
    # Where the stop lands is up to the scheduler; the bound holds anywhere.
    run = replay(tmp_path, stop_at_cycle=200)
    s = run["stats"]
    assert s["cycles"] == DEMO_CYCLES
    assert s["model_cycles"] >= DEMO_CYCLES - 3, run["stdout"]
    assert s["deadline"]["slowdowns"] == 0
    assert_every_cycle_complete(run, DEMO_CYCLES)


def test_bad_stall_specifications_are_refused(tmp_path):
    for bad in ["300", "x:150", "300:-1", "300:abc", "300:999999"]:
        done = subprocess.run([RSU, "replay", "--recording", RECORDING, "--quiet",
                               "--inject-stall", bad], capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, bad
        assert "--inject-stall" in done.stderr
