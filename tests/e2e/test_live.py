"""End to end, live mode: `i2x-rsu live` at the board's 100 ms period with the
real NTCIP 1202 TSCBM blob arriving over UDP on loopback (plus one malformed
datagram) and the committed recording as its perception feed. The decoded
payloads must carry the blob's signal state; the bad datagram must be counted
and cost nothing else; a controller that falls silent must be flagged stale.
"""
import json
import os
import socket
import subprocess
import time

RSU = os.environ["I2X_RSU"]
INSPECT = os.environ["I2X_INSPECT"]
SOURCE = os.environ["I2X_SOURCE_DIR"]
SHARED = os.environ["I2X_SHARED_DATA"]
DEMO = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")
TRACKS = os.path.join(DEMO, "tracks_observed.csv")
BLOB = os.path.join(SHARED, "tscbm/spat_1721238398773.bin")


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_live_tscbm_over_udp(tmp_path):
    port = free_udp_port()
    capture, stats = tmp_path / "live.cap", tmp_path / "stats.json"
    rsu = subprocess.Popen(
        [RSU, "live", "--tracks", TRACKS, "--tscbm", f"127.0.0.1:{port}", "--duration", "3",
         "--map", os.path.join(DEMO, "map.json"),
         "--signal-heads", os.path.join(DEMO, "traffic_lights.csv"),
         "--capture", str(capture), "--stats-json", str(stats), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    blob = open(BLOB, "rb").read()
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    # The start line is printed once every input is open: sending earlier could
    # lose datagrams to a socket not yet bound (start-up is slow on a loaded host).
    started = []
    while not (started and started[-1].startswith("i2x-rsu live:")):
        line = rsu.stderr.readline()
        assert line, "i2x-rsu ended before it started: " + "".join(started)
        started.append(line)
    for i in range(12):  # 1.2 s of 10 Hz SPaT, one malformed datagram among them
        sender.sendto(blob if i != 5 else b"\xcd\x10" + b"\x00" * 20, ("127.0.0.1", port))
        time.sleep(0.1)
    out, err = rsu.communicate(timeout=60)
    err = "".join(started) + err
    assert rsu.returncode == 0, err
    assert "controller alive" in err and "controller silent" in err

    s = json.load(open(stats))
    assert s["inputs"]["mode"] == "live"
    assert 25 <= s["cycles"] <= 31  # 3 s at 100 ms
    # The model by default; the deadline monitor may send CV for cycles it
    # would overrun on a loaded host, but the first cycle measures the model.
    assert s["model"]["runs"] >= 1
    assert s["model_cycles"] + sum(s["fallbacks"].values()) == s["cycles"]
    assert s["inputs"]["rejected"]["tscbm_wrong_length"] == 1
    assert s["inputs"]["signal"]["items"] == 12  # every datagram taken in, the bad one too
    assert s["inputs"]["signal"]["group_updates"] == 11 * 8  # 8 mapped phases per good one

    lines = subprocess.run([INSPECT, "payload", str(capture)], capture_output=True, text=True,
                           check=True).stdout.splitlines()
    records = [json.loads(line) for line in lines[:-1]]
    assert json.loads(lines[-1])["summary"]["rejected"] == 0
    fresh = [r for r in records if r["signal"]["groups"] and not r["signal"]["controller_stale"]]
    assert fresh, "no payload carried the controller's live state"
    groups = {g["group_id"]: g for g in fresh[len(fresh) // 2]["signal"]["groups"]}
    # The blob: vehicle phases 2 and 6 green, 1, 3, 4, 5, 7, 8 red (one-to-one mapping);
    # colours as SignalColor numbers.
    red, green = 1, 3
    assert {i for i, g in groups.items() if g["color"] == green} == {2, 6}
    assert {i for i, g in groups.items() if g["color"] == red} == {1, 3, 4, 5, 7, 8}
    assert groups[1]["min_end_s"] <= 4.0
    assert records[-1]["signal"]["controller_stale"]
