"""End to end under a flood (issue 18, item 3): while `i2x-rsu live` runs on
loopback with a valid UDP track feed (i2x-track-feed playing the committed
recording at 10 Hz) and the real TSCBM blob at 10 Hz, 100,000 malformed
datagrams - track-shaped, TSCBM-shaped, payload-shaped and empty - arrive at
full rate on both input ports. Every valid perception frame and SPaT blob
must still be used, every malformed datagram counted by its cause (or as
dropped by the kernel), and every cycle must still send its prediction.
Bounded in time: about 10 s of live mode.

Latency is printed (quiet run against flood run), not asserted: timing on a
shared CI host is the benchmarks' job.
"""
import json
import os
import socket
import subprocess
import threading
import time

RSU = os.environ["I2X_RSU"]
FEED = os.environ["I2X_TRACK_FEED"]
SOURCE = os.environ["I2X_SOURCE_DIR"]
SHARED = os.environ["I2X_SHARED_DATA"]
DEMO = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")
TRACKS = os.path.join(DEMO, "tracks_observed.csv")
BLOB = open(os.path.join(SHARED, "tscbm/spat_1721238398773.bin"), "rb").read()

VALID_FRAMES = 60  # 6 s of perception at 10 Hz
MALFORMED = 100_000


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def malformed_kinds():
    """(name, bytes, port key) of each malformed kind, sent in turn."""
    track_shaped = b"\x08\x00\x00\x00I2XT" + bytes(range(64))  # identifier right, table not
    payload_shaped = b"\x08\x00\x00\x00I2XP" + bytes(200)  # a prediction fragment's identifier
    tscbm_bad_phase = bytearray(BLOB)
    tscbm_bad_phase[2] = 7  # block 1 claims phase 7
    return [
        ("track", track_shaped, "feed"),
        ("payload", payload_shaped, "feed"),
        ("empty", b"", "feed"),
        ("tscbm", bytes(tscbm_bad_phase), "tscbm"),
        ("payload", payload_shaped, "tscbm"),
        ("empty", b"", "tscbm"),
    ]


def run_live(tmp_path, name, flood):
    ports = {"feed": free_udp_port(), "tscbm": free_udp_port()}
    stats = tmp_path / f"{name}.json"
    capture = tmp_path / f"{name}.cap"
    rsu = subprocess.Popen(
        [RSU, "live", "--tracks-udp", f"127.0.0.1:{ports['feed']}",
         "--tscbm", f"127.0.0.1:{ports['tscbm']}", "--duration", "8",
         "--map", os.path.join(DEMO, "map.json"),
         "--signal-heads", os.path.join(DEMO, "traffic_lights.csv"),
         "--capture", str(capture), "--stats-json", str(stats), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    started = []
    while not (started and started[-1].startswith("i2x-rsu live:")):
        line = rsu.stderr.readline()
        assert line, "i2x-rsu ended before it started: " + "".join(started)
        started.append(line)

    feed = subprocess.Popen([FEED, "--tracks", TRACKS, "--to", f"127.0.0.1:{ports['feed']}",
                             "--frames", str(VALID_FRAMES)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    blobs_sent = []

    def spat():
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _ in range(VALID_FRAMES):
            s.sendto(BLOB, ("127.0.0.1", ports["tscbm"]))
            blobs_sent.append(1)
            time.sleep(0.1)

    spat_thread = threading.Thread(target=spat)
    spat_thread.start()
    sent = {"feed": {}, "tscbm": {}}
    flood_s = 0.0
    if flood:
        time.sleep(0.5)  # a quiet half second first, then the flood beside the valid inputs
        kinds = malformed_kinds()
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        start = time.monotonic()
        for i in range(MALFORMED):
            kind, data, port = kinds[i % len(kinds)]
            s.sendto(data, ("127.0.0.1", ports[port]))
            sent[port][kind] = sent[port].get(kind, 0) + 1
            if time.monotonic() - start > 5.0:  # bounded even on a slow host
                break
        flood_s = time.monotonic() - start
    spat_thread.join()
    feed_out, feed_err = feed.communicate(timeout=60)
    assert feed.returncode == 0, feed_err
    out, err = rsu.communicate(timeout=60)
    assert rsu.returncode == 0, "".join(started) + err
    return json.load(open(stats)), sent, len(blobs_sent), flood_s, out


def test_flood_costs_no_valid_input_and_every_malformed_datagram_is_counted(tmp_path):
    quiet, _, _, _, _ = run_live(tmp_path, "quiet", flood=False)
    s, sent, blobs, flood_s, summary = run_live(tmp_path, "flood", flood=True)
    total = sum(sum(k.values()) for k in sent.values())
    print(f"\nflood: {total} malformed datagrams in {flood_s:.2f} s")
    for run, st in (("quiet", quiet), ("flood", s)):
        lat = st["latency"]["total"]
        print(f"{run}: {st['cycles']} cycles, total p50 {lat['p50_ms']:.3f} ms, "
              f"p99 {lat['p99_ms']:.3f} ms, max {lat['max_ms']:.3f} ms, "
              f"frames accepted {st['inputs']['feed_frames_accepted']}")
    print(summary)
    r = s["inputs"]["rejected"]
    print(json.dumps({k: v for k, v in r.items() if v}, indent=1))

    # Every valid perception frame and SPaT blob was taken in.
    assert s["inputs"]["feed_frames_accepted"] == VALID_FRAMES
    assert s["inputs"]["signal"]["group_updates"] == blobs * 8
    # Every malformed datagram is counted by cause, or as dropped by the kernel.
    feed = sent["feed"]
    assert r["feed_verify_failed"] + r["feed_socket_kernel_dropped"] >= feed["track"]
    assert (r["feed_verify_failed"] + r["feed_bad_identifier"] + r["feed_too_short"] +
            r["feed_socket_kernel_dropped"]) == sum(feed.values())
    tscbm = sent["tscbm"]
    assert (r["tscbm_bad_phase_number"] + r["tscbm_wrong_length"] +
            r["tscbm_socket_kernel_dropped"]) == sum(tscbm.values())
    # The cycle ran every tick and each one sent its prediction.
    assert 75 <= s["cycles"] <= 81
    assert s["payload"]["fragments"] >= s["cycles"]
    assert s["drops"]["send_failed"] == 0
