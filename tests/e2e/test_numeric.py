"""End to end, the numeric path (issue 19): the committed recording through
`i2x-rsu replay --numeric fixed` runs the fixed-point model on every cycle, its
payload decodes, and its predictions stay near the float model's of the same
cycles; `--numeric` overrides the board profile's `[model] numeric` both ways
and a bad value of either is refused with a clear error.

A short slice of the demo (CYCLES cycles, about 4 s of fixed-point runs here)
keeps it fast; the deadline is lifted so that every cycle runs the model however
loaded the host is (this checks numbers, not timing).
"""
import json
import math
import os
import subprocess
from collections import defaultdict

import pytest

RSU = os.environ["I2X_RSU"]
INSPECT = os.environ["I2X_INSPECT"]
SOURCE = os.environ["I2X_SOURCE_DIR"]
RECORDING = os.path.join(SOURCE, "sim/sample/recordings/demo_medium_0_sparse_r0")
PROFILE = os.path.join(SOURCE, "boards/profiles/host-x86_64.toml")
CYCLES = 120
MTU = 1200
# Fixed vs float through the payload (0.1 m units): the golden bounds of the
# fixed model against the float one (I2xTrajRtFixedGolden: mean 5.6 cm, last
# step 10.8 cm) plus the payload's quantiser (0.1 m units, both runs rounded).
# Measured on these cycles: mean 0.074 m, 95th percentile 0.185 m (with the
# generated fixed model's init()-in-scratch bug: 1.13 m mean).
MEAN_BOUND_M = 0.056 + 0.1
P95_BOUND_M = 0.108 + 0.2


def replay(out, *args, cycles=CYCLES, capture=True, before=()):
    stats = out / "stats.json"
    cmd = [RSU, *before, "replay", "--recording", RECORDING, "--stats-json", str(stats), "--quiet",
           "--deadline-ms", "3600000", "--max-cycles", str(cycles), *args]
    if capture:
        cmd += ["--capture", str(out / "payloads.cap")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    result = {"done": done, "stats": None, "records": None}
    if done.returncode == 0:
        result["stats"] = json.load(open(stats))
    if done.returncode == 0 and capture:
        lines = subprocess.run([INSPECT, "payload", str(out / "payloads.cap")],
                               capture_output=True, text=True, check=True,
                               timeout=300).stdout.splitlines()
        records = [json.loads(line) for line in lines]
        result["records"], result["summary"] = records[:-1], records[-1]["summary"]
    return result


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for numeric in ("fixed", "float"):
        folder = tmp_path_factory.mktemp(numeric)
        out[numeric] = replay(folder, "--numeric", numeric)
        assert out[numeric]["done"].returncode == 0, out[numeric]["done"].stderr
    return out


def profile_with(tmp_path, numeric):
    """host-x86_64's profile with `numeric = "NUMERIC"` (None: no numeric key)."""
    text = open(PROFILE).read()
    assert 'numeric = "float"' in text
    path = tmp_path / f"board_{numeric}.toml"
    lines = [line for line in text.splitlines() if numeric is not None
             or not line.startswith("numeric")]
    path.write_text("\n".join(lines).replace('numeric = "float"', f'numeric = "{numeric}"') + "\n")
    return str(path)


def test_fixed_runs_the_model_on_every_cycle_and_its_payload_decodes(runs):
    r = runs["fixed"]
    s = r["stats"]
    assert s["numeric"] == "fixed" and s["model"]["numeric"] == "fixed"
    assert s["predictor"] == "i2xtraj-rt (generated, fixed point)"
    assert s["cycles"] == CYCLES and s["model_cycles"] == CYCLES
    assert s["model"]["runs"] == CYCLES and s["model"]["index_errors"] == 0
    assert s["model"]["saturated_inputs"] >= 0
    assert s["payload"]["fragments"] > CYCLES
    assert r["summary"]["rejected"] == 0 and not r["summary"]["truncated_tail"]
    assert r["summary"]["records"] == s["payload"]["fragments"]
    for rec in r["records"]:
        assert rec["status"] == "accepted" and rec["bytes"] <= MTU
    out = r["done"].stdout
    assert "(fixed point)" in out and "inputs saturated" in out, out
    assert "fixed point" in r["done"].stderr  # the start-up line names the path


def test_only_the_selected_models_arena_is_allocated(runs):
    fixed, flt = runs["fixed"]["stats"]["model"], runs["float"]["stats"]["model"]
    assert flt["numeric"] == "float" and runs["float"]["stats"]["numeric"] == "float"
    assert "saturated_inputs" in flt and flt["saturated_inputs"] == 0
    # The generated models' workspaces: fixed 2.66 MB, float 6.60 MB (N = 256).
    assert 0 < fixed["scratch_bytes"] < flt["scratch_bytes"]
    assert 0 < fixed["persistent_bytes"] < flt["persistent_bytes"]


def points_by_key(records):
    out = {}
    for r in records:
        for a in r["agents"]:
            for m in a["modes"]:
                out[(r["cycle"], a["track_id"], m["scene"])] = m["points"]
    return out


def test_fixed_predictions_stay_near_the_float_models(runs):
    fixed = points_by_key(runs["fixed"]["records"])
    flt = points_by_key(runs["float"]["records"])
    assert fixed.keys() == flt.keys()
    # Modes are joint scenes sorted by probability; two close scene
    # probabilities may swap between the paths, so each (cycle, agent) takes
    # the best matching of its modes: the mean over modes of the nearest.
    per_agent = defaultdict(list)
    for (cycle, track, scene), pts in fixed.items():
        per_agent[(cycle, track)].append(scene)
    errors = []
    for (cycle, track), scenes in per_agent.items():
        for k in scenes:
            a = fixed[(cycle, track, k)]
            best = min(
                sum(math.dist(p, q) for p, q in zip(a, flt[(cycle, track, j)])) / len(a)
                for j in scenes)
            errors.append(best)
    errors.sort()
    mean, p95 = sum(errors) / len(errors), errors[int(0.95 * len(errors))]
    print(f"\nfixed vs float payload, {len(errors)} agent-modes over {CYCLES} cycles: "
          f"mean {mean:.3f} m, p95 {p95:.3f} m, max {errors[-1]:.3f} m")
    assert mean <= MEAN_BOUND_M and p95 <= P95_BOUND_M


def test_numeric_option_overrides_the_profile_both_ways(tmp_path):
    fixed_profile = profile_with(tmp_path, "fixed")
    cases = [([], "float"), (["--profile", fixed_profile], "fixed"),
             (["--profile", fixed_profile, "--numeric", "float"], "float"),
             (["--numeric", "fixed"], "fixed")]
    for i, (args, want) in enumerate(cases):
        folder = tmp_path / f"case{i}"
        folder.mkdir()
        r = replay(folder, *args, cycles=2, capture=False)
        assert r["done"].returncode == 0, r["done"].stderr
        assert r["stats"]["numeric"] == want, args
        assert r["stats"]["model"]["numeric"] == want, args
        assert r["stats"]["model_cycles"] == 2


def test_numeric_in_a_config_file(tmp_path):
    config = tmp_path / "rsu.toml"
    config.write_text('[replay]\nnumeric = "fixed"\n')
    r = replay(tmp_path, cycles=2, capture=False, before=("--config", str(config)))
    assert r["done"].returncode == 0, r["done"].stderr
    assert r["stats"]["numeric"] == "fixed"


def test_a_bad_numeric_value_is_refused_with_a_clear_error(tmp_path):
    r = replay(tmp_path, "--numeric", "double", cycles=2, capture=False)
    assert r["done"].returncode != 0
    assert "--numeric: double not in {float,fixed}" in r["done"].stderr, r["done"].stderr
    r = replay(tmp_path, "--profile", profile_with(tmp_path, "int8"), cycles=2, capture=False)
    assert r["done"].returncode != 0
    assert "model.numeric: 'int8' is neither \"float\" nor \"fixed\"" in r["done"].stderr, \
        r["done"].stderr
    r = replay(tmp_path, "--profile", profile_with(tmp_path, None), cycles=2, capture=False)
    assert r["done"].returncode != 0
    assert "model.numeric: missing" in r["done"].stderr, r["done"].stderr


def test_help_documents_numeric():
    for mode in ("replay", "live"):
        done = subprocess.run([RSU, mode, "--help"], capture_output=True, text=True, timeout=60)
        assert done.returncode == 0
        assert "--numeric" in done.stdout and "float,fixed" in done.stdout
