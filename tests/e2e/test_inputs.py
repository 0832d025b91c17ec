"""End to end: malformed start-up inputs of `i2x-rsu` are clear errors that
name the file (and line, key or field), never an abort, never silently
accepted (issue 18, defects 1, 9, 10, 11 and 13's summary).
"""
import json
import os
import shutil
import socket
import subprocess

RSU = os.environ["I2X_RSU"]
SOURCE = os.environ["I2X_SOURCE_DIR"]
RECORDING = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")
PROFILE = os.path.join(SOURCE, "boards/profiles/host-x86_64.toml")


def rsu(*args, timeout=120):
    done = subprocess.run([RSU, *args], capture_output=True, text=True, timeout=timeout)
    assert done.returncode >= 0, "killed by signal %d: %s" % (-done.returncode, done.stderr)
    return done


def recording_with(tmp_path, name, text):
    """A copy of the demo recording with one file replaced."""
    rec = tmp_path / "rec"
    shutil.copytree(RECORDING, rec)
    (rec / name).write_text(text)
    return rec


def test_a_map_of_the_wrong_shape_is_an_error_not_an_abort(tmp_path):
    good = json.load(open(os.path.join(RECORDING, "map.json")))
    bad_center = dict(good, INTERSECTION=dict(good["INTERSECTION"], center=["a", "b"]))
    for i, (text, want) in enumerate([("[1,2,3]", "not a JSON object"),
                                      (json.dumps(bad_center), "center"),
                                      (json.dumps(dict(good, INTERSECTION=dict(
                                          good["INTERSECTION"], diameter=-5))), "diameter"),
                                      (json.dumps(dict(good, INTERSECTION=dict(
                                          good["INTERSECTION"], diameter=1e300))), "diameter")]):
        path = tmp_path / ("map_%d.json" % i)
        path.write_text(text)
        done = rsu("replay", "--recording", RECORDING, "--map", str(path), "--quiet",
                   "--max-cycles", "1")
        assert done.returncode == 2, done.stderr
        assert str(path) in done.stderr and want in done.stderr, done.stderr


def test_a_bad_signal_heads_file_is_refused(tmp_path):
    header = open(os.path.join(RECORDING, "traffic_lights.csv")).readline()
    rec = recording_with(tmp_path, "traffic_lights.csv", header)
    done = rsu("replay", "--recording", str(rec), "--quiet", "--max-cycles", "1")
    assert done.returncode == 2 and "no signal-head rows" in done.stderr, done.stderr


def test_a_serial_baud_that_is_no_number_is_an_error_not_an_abort():
    done = rsu("live", "--serial", "/dev/ttyNOPE:abc", "--tracks",
               os.path.join(RECORDING, "tracks_observed.csv"), "--predictor", "cv",
               "--duration", "0.1")
    assert done.returncode != 0
    assert "BAUD 'abc' is not a number" in done.stderr, done.stderr


def write_config(tmp_path, text):
    path = tmp_path / "rsu.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(path)


def test_config_unknown_keys_and_syntax_errors_name_file_line_and_key(tmp_path):
    cases = [
        ('[replay]\nquiet = true\nmax-cycle = 5\n', ":3:", "unknown key 'max-cycle' in [replay]"),
        ('[replay]\nqiet = true\n', ":2:", "unknown key 'qiet'"),
        ('bogus = 1\n', ":1:", "unknown key 'bogus'"),
        ('[replay]\nquiet = \n', ":2:", ""),
        ('[replay\nquiet = true\n', ":1:", ""),
        (b'[replay]\n\x00\xff\xfe binary\n', ":2:", ""),
        ('[nomode]\nquiet = true\n', ":1:", "unknown key 'nomode'"),
    ]
    for text, line, want in cases:
        path = write_config(tmp_path, text)
        done = rsu("--config", path, "replay", "--recording", RECORDING, "--max-cycles", "1")
        assert done.returncode == 2, (text, done.stderr)
        assert path + line in done.stderr and want in done.stderr, (text, done.stderr)


def test_a_valid_config_file_still_sets_options(tmp_path):
    path = write_config(tmp_path, '[replay]\nquiet = true\nmax-cycles = 3\npredictor = "cv"\n')
    done = rsu("--config", path, "replay", "--recording", RECORDING)
    assert done.returncode == 0, done.stderr
    assert "replay summary: 3 cycles (0 model, 3 constant-velocity)" in done.stdout


def profile_with_mtu(tmp_path, mtu):
    path = tmp_path / ("mtu_%d.toml" % mtu)
    text = open(PROFILE).read()
    assert "mtu = 1200" in text
    path.write_text(text.replace("mtu = 1200", "mtu = %d" % mtu, 1))
    return str(path)


def test_an_mtu_the_encoder_cannot_fill_is_refused_at_start_up(tmp_path):
    for mtu, want in [(65507, "outside"), (256, "needs at least"), (300, "needs at least"),
                      (400, "needs at least")]:
        done = rsu("replay", "--recording", RECORDING, "--profile",
                   profile_with_mtu(tmp_path, mtu), "--quiet", "--max-cycles", "1")
        assert done.returncode == 2, (mtu, done.stdout)
        assert "mtu" in done.stderr and want in done.stderr, done.stderr


def test_the_smallest_accepted_mtu_sends_every_cycle_with_agents(tmp_path):
    done = rsu("replay", "--recording", RECORDING, "--profile", profile_with_mtu(tmp_path, 256),
               "--quiet", "--max-cycles", "1")
    smallest = int(done.stderr.split("needs at least ")[1].split()[0])
    stats = tmp_path / "stats.json"
    done = rsu("replay", "--recording", RECORDING, "--profile",
               profile_with_mtu(tmp_path, smallest), "--quiet", "--max-cycles", "100",
               "--stats-json", str(stats), "--predictor", "cv")
    assert done.returncode == 0, done.stderr
    s = json.load(open(stats))
    assert s["payload"]["fragments"] >= 100 and s["payload"]["max_fragment_bytes"] <= smallest
    assert s["drops"]["encode_errors"] == 0 and s["drops"]["agents_over_budget"] == 0
    assert s["agents_predicted"] > 1000


def free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_cycles_with_no_agents_are_not_called_model_failures(tmp_path):
    stats = tmp_path / "stats.json"
    done = rsu("live", "--tracks-udp", "127.0.0.1:%d" % free_udp_port(),
               "--tscbm", "127.0.0.1:%d" % free_udp_port(), "--duration", "1",
               "--map", os.path.join(RECORDING, "map.json"),
               "--signal-heads", os.path.join(RECORDING, "traffic_lights.csv"),
               "--quiet", "--stats-json", str(stats))
    assert done.returncode == 0, done.stderr
    s = json.load(open(stats))
    assert s["cycles"] >= 5
    assert s["model"]["declined_no_agents"] == s["fallbacks"]["no_agents"] == s["cycles"]
    assert s["fallbacks"]["model_failed"] == 0
    assert "no agents %d, model failed 0" % s["cycles"] in done.stdout, done.stdout
