#!/usr/bin/python3
"""Soak: the demo recording looped to MINUTES of recorded time through
`i2x-rsu replay --loop` as fast as possible, then checked:

- resident memory: every recorded minute after the first within --rss-mb
  (default 1 MB) of the first minute's;
- latency drift: each full minute's cycle p99 within --p99-ratio (default 1.5)
  of the first minute's (0: report only);
- payload continuity: every cycle number from 0 on, each with all its
  fragments, each fragment verified by `i2x-inspect payload`;
- counters: no encode or send errors, every cycle counted.

Prints one line per minute and exits 1 with the reasons when a check fails.
The long run (an hour of recorded time, about 1.5 min of CPU on a host):

    /usr/bin/python3 tests/soak/soak.py --minutes 60 \\
        --rsu build/host-release/runtime/i2x-rsu \\
        --inspect build/host-release/io/inspect/i2x-inspect
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

SOURCE = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RECORDING = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")
PASS_S = 60.1  # the demo's 601 frames at 10 Hz


def check_continuity(inspect, capture):
    """Problems in the capture's fragment stream, and the cycles it holds."""
    problems, expected, seen, count = [], 0, set(), None
    proc = subprocess.Popen([inspect, "payload", capture], stdout=subprocess.PIPE, text=True)
    summary = None
    for line in proc.stdout:
        r = json.loads(line)
        if "summary" in r:
            summary = r["summary"]
            continue
        if r["status"] != "accepted":
            problems.append("fragment of cycle %s: %s" % (r.get("cycle"), r["status"]))
            continue
        if r["cycle"] != expected:  # a new cycle starts: the last one must be complete
            if seen != set(range(count or 0)):
                problems.append("cycle %d incomplete: %s of %s" % (expected, sorted(seen), count))
            if r["cycle"] != expected + 1:
                problems.append("cycle %d follows %d" % (r["cycle"], expected))
            expected, seen = r["cycle"], set()
        seen.add(r["fragment_index"])
        count = r["fragment_count"]
    proc.wait()
    if seen != set(range(count or 0)):
        problems.append("last cycle %d incomplete" % expected)
    if summary is None or summary.get("rejected", 1) != 0 or summary.get("truncated_tail"):
        problems.append("capture summary: %s" % summary)
    return problems, expected + 1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--minutes", type=float, default=60.0, help="recorded minutes (default 60)")
    ap.add_argument("--rsu", default=os.path.join(SOURCE, "build/host-release/runtime/i2x-rsu"))
    ap.add_argument("--inspect",
                    default=os.path.join(SOURCE, "build/host-release/io/inspect/i2x-inspect"))
    ap.add_argument("--rss-mb", type=float, default=1.0)
    ap.add_argument("--p99-ratio", type=float, default=1.5)
    ap.add_argument("--out", help="keep minutes.jsonl, stats.json and the capture here")
    ap.add_argument("extra", nargs="*", help="more i2x-rsu replay options (after --)")
    a = ap.parse_args()
    out = a.out or tempfile.mkdtemp(prefix="i2x_soak_")
    os.makedirs(out, exist_ok=True)
    minutes_path, stats_path = os.path.join(out, "minutes.jsonl"), os.path.join(out, "stats.json")
    capture = os.path.join(out, "payloads.cap")
    passes = max(1, math.ceil(a.minutes * 60.0 / PASS_S))
    cmd = [a.rsu, "replay", "--recording", RECORDING, "--quiet", "--loop", str(passes),
           "--minute-stats", minutes_path, "--stats-json", stats_path, "--capture", capture,
           *a.extra]
    print("soak:", " ".join(cmd), flush=True)
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        print(done.stderr, file=sys.stderr)
        return 1
    sys.stderr.write(done.stderr)
    minutes = [json.loads(line) for line in open(minutes_path)]
    stats = json.load(open(stats_path))
    full = [m for m in minutes if m["cycles"] >= 590]
    failures = []
    base = full[0]
    print("minute  cycles  p50_ms  p99_ms  max_ms  rss_kb  model_cycles")
    for m in minutes:
        print("%6d  %6d  %6.2f  %6.2f  %6.1f  %6d  %d" % (
            m["minute"], m["cycles"], m["p50_ms"], m["p99_ms"], m["max_ms"], m["rss_kb"],
            m["model_cycles"]))
    rss = [m["rss_kb"] for m in minutes[1:]] or [base["rss_kb"]]
    growth_kb = max(rss) - base["rss_kb"]
    print("rss: first minute %d kB, largest after it %d kB (%+d kB); limit %.1f MB" % (
        base["rss_kb"], max(rss), growth_kb, a.rss_mb))
    if growth_kb > a.rss_mb * 1024:
        failures.append("RSS grew %d kB after the first minute" % growth_kb)
    worst = max(full, key=lambda m: m["p99_ms"])
    ratio = worst["p99_ms"] / base["p99_ms"] if base["p99_ms"] > 0 else 0.0
    print("p99: first minute %.2f ms, worst minute %d %.2f ms (%.2fx); limit %s" % (
        base["p99_ms"], worst["minute"], worst["p99_ms"], ratio,
        "%.2fx" % a.p99_ratio if a.p99_ratio > 0 else "none (report only)"))
    if a.p99_ratio > 0 and ratio > a.p99_ratio:
        failures.append("p99 drifted to %.2fx of the first minute's" % ratio)
    cycles = stats["cycles"]
    if cycles != passes * 601:
        failures.append("%d cycles, want %d" % (cycles, passes * 601))
    for key in ("encode_errors", "send_failed"):
        if stats["drops"][key]:
            failures.append("%s = %d" % (key, stats["drops"][key]))
    problems, in_capture = check_continuity(a.inspect, capture)
    print("payload: %d cycles in the capture, %d fragments, %d continuity problems" % (
        in_capture, stats["payload"]["fragments"], len(problems)))
    if in_capture != cycles:
        problems.append("capture holds %d cycles of %d" % (in_capture, cycles))
    failures += problems[:20]
    print("model cycles %d of %d; deadline %s" % (stats["model_cycles"], cycles,
                                                   json.dumps(stats["deadline"])))
    if not a.out:
        os.remove(capture)
    if failures:
        print("soak FAILED:\n  " + "\n  ".join(failures))
        return 1
    print("soak passed: %.0f recorded minutes" % (cycles / 600.0))
    return 0


if __name__ == "__main__":
    sys.exit(main())
