"""End to end: `i2x-rsu replay --http` as an operations centre scrapes it.

- Every counter in /metrics after a replay equals the end-of-run summary's
  value (--stats-json), and nothing in /metrics goes unchecked; /metrics
  scraped during the run only ever counts up.
- /snapshot and /map go uncompressed even to a client that accepts Brotli
  and gzip, as every browser does (the library's Brotli runs at quality 11:
  tens of milliseconds of a core per snapshot, ten times a second).
- /events streams one snapshot per published cycle (Server-Sent Events), at
  most two streams at once: a third is refused with 503 and still gets
  /snapshot.
- /healthz is 200 while the controller talks and the cycle keeps its period,
  503 (saying why) when the controller goes silent, and 503 once no cycle
  runs any more (the missed-period rules: http_view_test.cc).
"""
import json
import os
import re
import signal
import socket
import subprocess
import time
import urllib.error
import urllib.request

RSU = os.environ["I2X_RSU"]
SOURCE = os.environ["I2X_SOURCE_DIR"]
DEMO = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")


def get(url, timeout=5):
    """(status, body) of a GET; HTTP errors are answers too."""
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, e.read().decode()


class Rsu:
    """i2x-rsu with --http on a free port, its address read from its log."""

    def __init__(self, args, tmp_path):
        self.err_path = tmp_path / "rsu.err"
        self.err = open(self.err_path, "w")
        self.proc = subprocess.Popen([RSU, *args, "--http", "127.0.0.1:0", "--quiet"],
                                     stdout=subprocess.PIPE, stderr=self.err, text=True)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            m = re.search(r"serving http://([0-9.]+:[0-9]+)/", self.err_path.read_text())
            if m:
                self.base = "http://" + m.group(1)
                return
            assert self.proc.poll() is None, self.err_path.read_text()
            time.sleep(0.05)
        raise AssertionError("no http line: " + self.err_path.read_text())

    def get(self, path):
        return get(self.base + path)

    def wait_finished(self, timeout=60):
        """Until /healthz says the run has ended (the summary is written)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            status, body = self.get("/healthz")
            if "the run has ended" in body:
                return status, body
            time.sleep(0.05)
        raise AssertionError("the run did not end: " + self.err_path.read_text())

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        out, _ = self.proc.communicate(timeout=30)
        self.err.close()
        return self.proc.returncode, out


def parse_metrics(text):
    """{(name, frozenset(labels)): value} and {family: type}."""
    samples, types = {}, {}
    for line in text.splitlines():
        if line.startswith("# TYPE "):
            _, _, name, kind = line.split()
            types[name] = kind
            continue
        if not line or line.startswith("#"):
            continue
        m = re.fullmatch(r'([a-zA-Z_:][a-zA-Z0-9_:]*)(?:\{(.*)\})? (\S+)', line)
        assert m, line
        labels = frozenset(re.findall(r'([a-zA-Z_]+)="([^"]*)"', m.group(2) or ""))
        key = (m.group(1), labels)
        assert key not in samples, line
        samples[key] = float(m.group(3))
    return samples, types


def family_of(name, types):
    for suffix in ("_bucket", "_sum", "_count"):
        base = name[: -len(suffix)] if name.endswith(suffix) else None
        if base and types.get(base) == "histogram":
            return base
    return name


def expected_counters(stats):
    """Each counter /metrics must show, with its value from the summary."""
    e = {}

    def put(name, value, **labels):
        e[(name, frozenset(labels.items()))] = value

    put("i2x_cycles_total", stats["cycles"])
    put("i2x_model_cycles_total", stats["model_cycles"])
    put("i2x_agent_predictions_total", stats["agents_predicted"])
    put("i2x_payload_fragments_total", stats["payload"]["fragments"])
    put("i2x_payload_bytes_total", stats["payload"]["bytes"])
    for outcome, n in stats["payload"]["radio"].items():
        put("i2x_radio_messages_total", n, outcome=outcome)
    for cause, n in stats["fallbacks"].items():
        put("i2x_fallback_cycles_total", n, cause=cause)
    for cause, n in stats["drops"].items():
        if cause == "deadline_overruns":
            put("i2x_deadline_overruns_total", n)
        else:
            put("i2x_dropped_total", n, cause=cause)
    for cause, n in stats["inputs"]["rejected"].items():
        put("i2x_input_rejected_total", n, cause=cause)
    for count, n in stats["inputs"]["signal"].items():
        put("i2x_signal_input_total", n, count=count)
    for count in ("perception_frames", "ticks_without_frame", "feed_frames_accepted"):
        if count in stats["inputs"]:
            put("i2x_perception_input_total", stats["inputs"][count], count=count)
    model = stats["model"]
    if model is not None:
        for n_max, n in model["runs_per_n_max"].items():
            put("i2x_model_runs_total", n, n_max=n_max)
        for key in ("declined_no_agents", "agents_cut", "agents_coasting", "index_errors",
                    "saturated_inputs", "saturated_map_inputs", "head_cycles_unknown",
                    "head_cycles_next_duration_unknown",
                    "durations_learned"):
            put(f"i2x_model_{key}_total", model[key])
    for stage in stats["latency"]:
        put("i2x_cycle_stage_seconds_count", stats["cycles"], stage=stage)
    return e


def check_metrics_equal_summary(samples, types, stats):
    expected = expected_counters(stats)
    counters = {k: v for k, v in samples.items()
                if types.get(family_of(k[0], types)) == "counter"
                or (types.get(family_of(k[0], types)) == "histogram" and k[0].endswith("_count"))}
    assert set(counters) == set(expected), (set(counters) ^ set(expected))
    for key, value in expected.items():
        assert counters[key] == value, (key, counters[key], value)
    # The gauges the summary also has.
    assert samples[("i2x_payload_max_fragment_bytes", frozenset())] == \
        stats["payload"]["max_fragment_bytes"]
    for stage, lat in stats["latency"].items():
        top = samples[("i2x_cycle_stage_max_seconds", frozenset({("stage", stage)}))]
        assert abs(top * 1e3 - lat["max_ms"]) < 1e-5, (stage, top, lat)
        assert samples[("i2x_cycle_stage_seconds_bucket",
                        frozenset({("stage", stage), ("le", "+Inf")}))] == stats["cycles"]
    if stats["model"] is not None:
        assert sum(v for (name, _), v in samples.items() if name == "i2x_model_runs_total") == \
            stats["model"]["runs"]
        # The numeric path that ran, as the summary names it.
        assert samples[("i2x_model_info", frozenset({("numeric", stats["numeric"])}))] == 1
        assert stats["numeric"] == stats["model"]["numeric"]


def test_metrics_equal_the_summary(tmp_path):
    radio = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    radio.bind(("127.0.0.1", 0))
    stats_path = tmp_path / "stats.json"
    rsu = Rsu(["replay", "--recording", DEMO, "--realtime", "--max-cycles", "40",
               "--radio", f"127.0.0.1:{radio.getsockname()[1]}",
               "--stats-json", str(stats_path), "--http-hold"], tmp_path)
    try:
        scrapes = []
        while True:
            status, body = rsu.get("/healthz")
            if "the run has ended" in body:
                break
            samples, _ = parse_metrics(rsu.get("/metrics")[1])
            scrapes.append(samples)
            time.sleep(0.1)
        # Scraped while it ran: counters only ever grow, and the run was seen midway.
        cycles = [s[("i2x_cycles_total", frozenset())] for s in scrapes]
        assert cycles == sorted(cycles) and 0 < len([c for c in cycles if 0 < c < 40]), cycles
        for before, after in zip(scrapes, scrapes[1:]):
            for key, value in before.items():
                if key[0].endswith("_total"):
                    assert after[key] >= value, key

        status, text = rsu.get("/metrics")
        assert status == 200
        samples, types = parse_metrics(text)
        stats = json.loads(stats_path.read_text())
        assert stats["cycles"] == 40 and stats["payload"]["radio"]["sent"] > 0
        check_metrics_equal_summary(samples, types, stats)
    finally:
        code, _ = rsu.stop()
        radio.close()
    assert code == 0, rsu.err_path.read_text()


def silent_controller_log(tmp_path, after_s):
    """The demo's controller log, silent from `after_s` seconds on."""
    lines = open(os.path.join(DEMO, "can.log")).read().splitlines()
    first = float(lines[0].split(")")[0][1:])
    kept = [l for l in lines if float(l.split(")")[0][1:]) < first + after_s]
    path = tmp_path / "can_silent.log"
    path.write_text("\n".join(kept) + "\n")
    return path


def test_healthz_turns_503_on_a_stale_controller(tmp_path):
    can_log = silent_controller_log(tmp_path, 1.5)
    rsu = Rsu(["replay", "--recording", DEMO, "--can", str(can_log), "--realtime",
               "--max-cycles", "35", "--http-hold"], tmp_path)
    try:
        seen = []
        while True:
            status, body = rsu.get("/healthz")
            if "the run has ended" in body:
                break
            seen.append((status, body))
            time.sleep(0.05)
        final_status, final_body = status, body
        metrics, _ = parse_metrics(rsu.get("/metrics")[1])
    finally:
        code, _ = rsu.stop()
    assert code == 0
    ok = [i for i, (s, b) in enumerate(seen) if s == 200 and b.startswith("ok: cycle")]
    stale = [i for i, (s, b) in enumerate(seen) if s == 503 and "controller stale" in b]
    assert ok and stale, seen
    # Healthy while the controller talked, unhealthy once it fell silent, and it stays so.
    assert max(ok) < min(stale), seen
    assert all(s == 503 for s, _ in seen[min(stale):]), seen
    # After the run: no cycle runs, and the controller is still stale.
    assert final_status == 503
    assert "controller stale" in final_body
    assert metrics[("i2x_controller_stale", frozenset())] == 1
    assert metrics[("i2x_controller_age_seconds", frozenset())] > 1.0


def test_live_after_its_recording_ends(tmp_path):
    """`live` too: its counters equal its summary, and once its perception
    recording has ended (the process serving on) /healthz is 503."""
    tscbm = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tscbm.bind(("127.0.0.1", 0))
    port = tscbm.getsockname()[1]
    tscbm.close()
    tracks = tmp_path / "tracks.csv"
    rows = open(os.path.join(DEMO, "tracks_observed.csv")).read().splitlines()
    first_times = sorted({r.split(",")[1] for r in rows[1:]})[:5]
    tracks.write_text("\n".join([rows[0]] + [r for r in rows[1:]
                                             if r.split(",")[1] in first_times]) + "\n")
    stats_path = tmp_path / "stats.json"
    rsu = Rsu(["live", "--tracks", str(tracks), "--tscbm", f"127.0.0.1:{port}",
               "--map", os.path.join(DEMO, "map.json"), "--stats-json", str(stats_path),
               "--http-hold"], tmp_path)
    try:
        status, body = rsu.wait_finished()
        assert status == 503
        assert "no cycle is running" in body
        # A TSCBM input that never spoke: stale from the start.
        assert "controller stale: no valid update ever" in body
        samples, types = parse_metrics(rsu.get("/metrics")[1])
        stats = json.loads(stats_path.read_text())
        assert stats["inputs"]["perception_frames"] == 5
        check_metrics_equal_summary(samples, types, stats)
    finally:
        code, _ = rsu.stop()
    assert code == 0


def test_json_goes_uncompressed_to_a_browser(tmp_path):
    rsu = Rsu(["replay", "--recording", DEMO, "--realtime", "--max-cycles", "20", "--http-hold"],
              tmp_path)
    try:
        rsu.wait_finished()
        for path in ("/snapshot", "/map"):
            request = urllib.request.Request(rsu.base + path,
                                             headers={"Accept-Encoding": "gzip, deflate, br"})
            with urllib.request.urlopen(request, timeout=5) as r:
                assert r.headers.get("Content-Encoding") is None, (path, dict(r.headers))
                assert r.headers["Content-Type"].startswith("application/json"), path
                body = json.loads(r.read())
            assert body, path
        assert body["lanes"]
    finally:
        code, _ = rsu.stop()
    assert code == 0, rsu.err_path.read_text()


def read_event(stream):
    """The next `data:` event of a text/event-stream, parsed (comments skipped)."""
    data = None
    for raw in stream:
        line = raw.decode().rstrip("\n")
        if line.startswith("data: "):
            data = line[len("data: "):]
        elif line == "" and data is not None:
            return json.loads(data)


def test_events_stream_each_cycle_and_refuse_a_third_stream(tmp_path):
    rsu = Rsu(["replay", "--recording", DEMO, "--realtime", "--max-cycles", "60", "--http-hold"],
              tmp_path)
    streams = []
    try:
        for _ in range(2):
            streams.append(urllib.request.urlopen(rsu.base + "/events", timeout=5))
            assert streams[-1].headers["Content-Type"].startswith("text/event-stream")
        cycles = [read_event(streams[0])["cycle"] for _ in range(5)]
        assert cycles == sorted(set(cycles)), cycles  # each event a newer cycle
        assert read_event(streams[1])["published"]
        try:
            urllib.request.urlopen(rsu.base + "/events", timeout=5)
            raise AssertionError("a third stream was accepted")
        except urllib.error.HTTPError as e:
            assert e.code == 503 and "poll /snapshot" in e.read().decode()
        status, body = rsu.get("/snapshot")
        assert status == 200 and json.loads(body)["published"]
        streams.pop().close()  # a closed view frees its place (noticed at its next write)
        deadline = time.monotonic() + 10
        while True:
            try:
                streams.append(urllib.request.urlopen(rsu.base + "/events", timeout=5))
                break
            except urllib.error.HTTPError as e:
                assert e.code == 503 and time.monotonic() < deadline
                time.sleep(0.2)
        assert read_event(streams[-1])["published"]
    finally:
        for s in streams:
            s.close()
        code, _ = rsu.stop()
    assert code == 0, rsu.err_path.read_text()
