#!/usr/bin/python3
"""What the HTTP endpoint costs the cycle: the cycle's p99 latency in
`i2x-rsu replay --realtime` with /metrics and /snapshot scraped 10 times a
second and the live view open in headless Chromium, against the same replay
without --http, runs interleaved (off, on, off, on, ...) in one invocation so
both see the same host load. Target: p99 with the endpoint within 5 % of p99
without. Every run gets a generous --deadline-ms so that all cycles run the
model in both arms (a fallback cycle would make the p99 look better).

  /usr/bin/python3 bench/http_view_bench.py [--rounds 3] [--cycles 300]
      [--rsu build/host-release/runtime/i2x-rsu]

Prints each run's p50/p99/max of the cycle's total and predict stages (from
--stats-json) and the medians over the rounds with their ratio.
"""
import argparse
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

SOURCE = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(SOURCE / "tests/e2e"))
from chromium_cdp import CHROMIUM, Browser  # noqa: E402

DEMO = SOURCE / "sim/sample/recordings/demo_medium_0_sparse_r0"


def tree_cpu_seconds(root_pid):
    """User + system CPU of a process and its live descendants: what Chromium's
    browser, renderer and GPU processes cost the host's cores. Reaped
    children's time is left out: a renderer of an earlier page, reaped during
    a run, would bring its whole life's CPU into that run."""
    ticks = os.sysconf("SC_CLK_TCK")
    children = {}
    stats = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        pid, ppid = int(entry.name), int(fields[1])
        children.setdefault(ppid, []).append(pid)
        stats[pid] = int(fields[11]) + int(fields[12])  # utime stime
    total, todo = 0, [root_pid]
    while todo:
        pid = todo.pop()
        total += stats.get(pid, 0)
        todo += children.get(pid, [])
    return total / ticks


def scrape(base, stop, counts, nice):
    """/metrics and /snapshot, 10 times a second, as a Prometheus server and a second client would."""
    if nice:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
    while not stop.is_set():
        started = time.monotonic()
        for path in ("/metrics", "/snapshot"):
            try:
                with urllib.request.urlopen(base + path, timeout=2) as r:
                    r.read()
                counts[path] = counts.get(path, 0) + 1
            except OSError:
                pass
        stop.wait(max(0.0, 0.1 - (time.monotonic() - started)))
    counts["cpu_s"] = time.thread_time()


def run(rsu, cycles, stats_path, browser=None, http=False, nice=0, fifo=0):
    args = (["chrt", "--fifo", str(fifo)] if fifo else []) + [rsu, "replay", "--recording", str(DEMO), "--realtime", "--max-cycles", str(cycles),
            "--deadline-ms", "2000", "--quiet", "--stats-json", str(stats_path)]
    if http:
        args += ["--http", "127.0.0.1:0", "--http-hold"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    counts, stop, scraper, page_cycles = {}, threading.Event(), None, None
    browser_cpu_before = tree_cpu_seconds(browser.proc.pid)
    if http:
        for line in proc.stderr:
            m = re.search(r"serving (http://[0-9.]+:[0-9]+)/", line)
            if m:
                break
        base = m.group(1)
        browser.call("Page.navigate", url=base + "/")
        scraper = threading.Thread(target=scrape, args=(base, stop, counts, nice))
        scraper.start()
    publish_max_ms = None
    if http:
        for line in proc.stderr:
            if "serving until SIGINT/SIGTERM" in line:
                break
        stop.set()
        scraper.join()
        page_cycles = browser.evaluate("document.body.dataset.cycle")
        counts["browser_cpu_s"] = tree_cpu_seconds(browser.proc.pid) - browser_cpu_before
        browser.call("Page.navigate", url="about:blank")
        with urllib.request.urlopen(base + "/metrics", timeout=5) as r:
            m = re.search(r"^i2x_http_publish_max_seconds (\S+)$", r.read().decode(), re.M)
        publish_max_ms = float(m.group(1)) * 1e3
        proc.send_signal(signal.SIGTERM)
    proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    counts["rsu_cpu_s"] = usage.ru_utime + usage.ru_stime
    stats = json.loads(Path(stats_path).read_text())
    assert stats["model_cycles"] == stats["cycles"] == cycles, stats
    return stats, counts, page_cycles, publish_max_ms


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rsu", default=str(SOURCE / "build/host-release/runtime/i2x-rsu"))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--cycles", type=int, default=300)
    parser.add_argument("--fifo", type=int, default=50,
                        help="run i2x-rsu under SCHED_FIFO at this priority, as "
                             "boards/systemd/i2x-rsu.service does (0: the default policy)")
    parser.add_argument("--clients-nice", type=int, default=0,
                        help="run Chromium and the scraper at this niceness (an operator's "
                             "browser and Prometheus are not on the RSU; here they share its "
                             "cores)")
    a = parser.parse_args()
    assert CHROMIUM, "needs Debian's chromium (scripts/install-deps.sh)"
    tmp = Path(tempfile.mkdtemp(prefix="http_view_bench."))
    browser = Browser(tmp / "chromium", nice=a.clients_nice)
    browser.call("Page.enable")
    p99 = {False: [], True: []}
    try:
        for r in range(a.rounds):
            for http in (False, True):
                stats, counts, shown, publish_ms = run(a.rsu, a.cycles,
                                                       tmp / f"stats_{r}_{http}.json", browser,
                                                       http, a.clients_nice, a.fifo)
                t, p = stats["latency"]["total"], stats["latency"]["predict"]
                p99[http].append(t["p99_ms"])
                extra = (f"  scrapes /metrics {counts.get('/metrics', 0)} /snapshot "
                         f"{counts.get('/snapshot', 0)}, page at cycle {shown}, publish max "
                         f"{publish_ms:.3f} ms; Chromium CPU {counts['browser_cpu_s']:.1f} s, "
                         f"scraper CPU {counts['cpu_s']:.1f} s") if http else ""
                extra = f" (i2x-rsu CPU {counts['rsu_cpu_s']:.2f} s){extra}"
                print(f"round {r} {'endpoint+page' if http else 'no endpoint  '}: total p50 "
                      f"{t['p50_ms']:.3f} p99 {t['p99_ms']:.3f} max {t['max_ms']:.3f} ms; predict "
                      f"p99 {p['p99_ms']:.3f} ms{extra}", flush=True)
    finally:
        browser.close()
    off, on = statistics.median(p99[False]), statistics.median(p99[True])
    print(f"median p99 of the cycle: {off:.3f} ms without the endpoint, {on:.3f} ms with it "
          f"scraped at 10 Hz and the page open: ratio {on / off:.3f} (target <= 1.05)")


if __name__ == "__main__":
    main()
