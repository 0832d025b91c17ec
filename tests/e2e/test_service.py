"""End to end, as a service manager runs it: `i2x-rsu live` from the sample
/etc config (boards/systemd/i2x-rsu.toml, its paths pointed at the checkout)
under the sd_notify protocol of boards/systemd/i2x-rsu.service. It must say
READY=1 once its inputs are open, ping WATCHDOG=1 about once per 100 ms cycle,
and on SIGTERM finish the cycle, say STOPPING=1, exit 0 and leave a capture
whose every record is whole.
"""
import json
import os
import signal
import socket
import subprocess
import time

RSU = os.environ["I2X_RSU"]
INSPECT = os.environ["I2X_INSPECT"]
SOURCE = os.environ["I2X_SOURCE_DIR"]
DEMO = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def sample_config(tmp_path):
    """The shipped sample with the board's paths replaced by the checkout's."""
    text = open(os.path.join(SOURCE, "boards/systemd/i2x-rsu.toml")).read()
    for old, new in [
        ("/opt/i2x-rsu/board.toml", os.path.join(SOURCE, "boards/profiles/host-x86_64.toml")),
        ("/opt/i2x-rsu/signal_controller.dbc", os.path.join(SOURCE, "io/signal_controller.dbc")),
        ("/opt/i2x-rsu/model_card.json", os.path.join(SOURCE, "models/i2xtraj-rt/model_card.json")),
        ("/etc/i2x-rsu/map.json", os.path.join(DEMO, "map.json")),
        ("/etc/i2x-rsu/signal_heads.csv", os.path.join(DEMO, "traffic_lights.csv")),
        ("/var/lib/i2x-rsu/payloads.cap", str(tmp_path / "payloads.cap")),
        ('tracks-udp = "0.0.0.0:5400"', f'tracks = "{os.path.join(DEMO, "tracks_observed.csv")}"'),
        ('can = "can0"', f'tscbm = "127.0.0.1:{free_udp_port()}"'),
        ('radio = "127.0.0.1:1516"', f'radio = "127.0.0.1:{free_udp_port()}"'),
    ]:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "i2x-rsu.toml"
    path.write_text(text)
    return path


def test_live_under_a_service_manager(tmp_path):
    manager = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    notify_path = str(tmp_path / "notify")
    manager.bind(notify_path)
    manager.settimeout(30)
    env = dict(os.environ, NOTIFY_SOCKET=notify_path, WATCHDOG_USEC="2000000")
    stats = tmp_path / "stats.json"
    rsu = subprocess.Popen([RSU, "--config", str(sample_config(tmp_path)), "live",
                            "--stats-json", str(stats)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert manager.recv(256) == b"READY=1"
        start, pings = time.monotonic(), 0
        while time.monotonic() - start < 2.0:
            assert manager.recv(256) == b"WATCHDOG=1"
            pings += 1
        rsu.send_signal(signal.SIGTERM)
        out, err = rsu.communicate(timeout=30)
        rest = []
        manager.settimeout(1)
        try:
            while True:
                rest.append(manager.recv(256))
        except socket.timeout:
            pass
    finally:
        if rsu.poll() is None:
            rsu.kill()
        manager.close()
    assert rsu.returncode == 0, err
    assert 12 <= pings <= 25, pings  # 2 s at 10 Hz, on a loaded host
    assert rest and rest[-1] == b"STOPPING=1", rest
    cycles = json.load(open(stats))["cycles"]
    lines = subprocess.run([INSPECT, "payload", str(tmp_path / "payloads.cap")],
                           capture_output=True, text=True, check=True).stdout.splitlines()
    summary = json.loads(lines[-1])["summary"]
    assert summary["rejected"] == 0 and not summary["truncated_tail"]
    assert summary["accepted"] >= cycles  # at least the header fragment of every cycle
