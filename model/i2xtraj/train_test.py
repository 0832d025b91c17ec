import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from i2xtraj.__main__ import main
from i2xtraj.train import lr_factor

PACKAGE_DIR = Path(__file__).resolve().parents[1]
COMMON = ["--data", "synthetic:4", "--batch-scenes", "2", "--quiet", "--seed", "5"]


def _weights(run: Path):
    return torch.load(run / "checkpoint.pt", map_location="cpu")


def test_resume_continues_exactly_where_training_stopped(tmp_path):
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    assert main(["train", "--out", str(straight), "--epochs", "2", *COMMON]) == 0
    assert main(["train", "--out", str(resumed), "--epochs", "1", *COMMON]) == 0
    assert _weights(resumed)["epoch"] == 1
    assert main(["train", "--out", str(resumed), "--epochs", "2", "--resume", *COMMON]) == 0
    a, b = _weights(straight), _weights(resumed)
    assert (a["epoch"], a["step"]) == (b["epoch"], b["step"]) == (2, 4)
    for name, value in a["model"].items():
        assert torch.equal(value, b["model"][name]), name
    events = [json.loads(line)["event"] for line in (resumed / "train_log.jsonl").read_text().splitlines()]
    assert events.count("start") == 2 and events.count("epoch") == 2


def test_time_budget_stops_training_and_leaves_a_checkpoint(tmp_path):
    assert main(["train", "--out", str(tmp_path), "--epochs", "50", "--max-steps", "3", *COMMON]) == 0
    ckpt = _weights(tmp_path)
    assert ckpt["step"] == 3 and ckpt["epoch"] < 50


def _free_port():
    # A fixed port fails when another checkout runs this test at the same time.
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return str(s.getsockname()[1])


def test_two_process_data_parallel_training_with_gloo(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(PACKAGE_DIR), "OMP_NUM_THREADS": "1"}
    # -r 1 -t 1: Debian torch 1.13 on Python 3.11 cannot parse its own default "0" for these.
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", _free_port(), "-r", "1", "-t", "1",
           "-m", "i2xtraj", "train", "--out", str(tmp_path), "--epochs", "1", *COMMON]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240, cwd=PACKAGE_DIR)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ckpt = _weights(tmp_path)
    assert ckpt["world"] == 2
    # Four scenes, two per rank, batches of two: one optimiser step, gradients averaged over both ranks.
    assert ckpt["step"] == 1
    start = json.loads((tmp_path / "train_log.jsonl").read_text().splitlines()[0])
    assert start["world"] == 2 and start["samples"] == 4


def test_a_stop_inside_an_epoch_resumes_at_the_next_batch(tmp_path):
    common = ["--data", "synthetic:8", "--batch-scenes", "2", "--quiet", "--seed", "3"]
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    assert main(["train", "--out", str(straight), "--epochs", "1", *common]) == 0
    assert main(["train", "--out", str(resumed), "--epochs", "1", "--max-steps", "3", *common]) == 0
    mid = _weights(resumed)
    assert (mid["epoch"], mid["batch"], mid["step"]) == (0, 3, 3)
    assert main(["train", "--out", str(resumed), "--epochs", "1", "--resume", *common]) == 0
    a, b = _weights(straight), _weights(resumed)
    assert (a["epoch"], a["step"]) == (b["epoch"], b["step"]) == (1, 4)
    for name, value in a["model"].items():
        assert torch.equal(value, b["model"][name]), name


def test_init_carries_steps_and_time_of_the_run_it_starts_from(tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    assert main(["train", "--out", str(first), "--epochs", "1", *COMMON]) == 0
    assert main(["train", "--out", str(second), "--epochs", "1", "--init", str(first / "checkpoint.pt"),
                 "--lr-schedule", "cosine", *COMMON]) == 0
    a, b = _weights(first), _weights(second)
    assert b["step"] == a["step"] + 2 and b["elapsed_s"] >= a["elapsed_s"]
    assert b["init_from"]["step"] == a["step"] and b["epoch"] == 1


def test_cosine_schedule_warms_up_then_decays_to_the_floor():
    assert lr_factor("constant", 0, 0.7, 50, 0.02) == 1.0
    assert lr_factor("cosine", 0, 0.0, 50, 0.02) == pytest.approx(1 / 50)
    assert lr_factor("cosine", 49, 0.0, 50, 0.02) == pytest.approx(1.0)
    assert lr_factor("cosine", 100, 0.5, 50, 0.02) == pytest.approx(0.02 + 0.98 * 0.5)
    assert lr_factor("cosine", 100, 1.0, 50, 0.02) == pytest.approx(0.02)
    assert lr_factor("cosine", 100, 3.0, 50, 0.02) == pytest.approx(0.02)  # over budget: stays at the floor


def test_data_every_trains_on_every_nth_window(tmp_path):
    assert main(["train", "--out", str(tmp_path), "--epochs", "1", "--data-every", "2", *COMMON]) == 0
    start = json.loads((tmp_path / "train_log.jsonl").read_text().splitlines()[0])
    assert start["samples"] == 2 and _weights(tmp_path)["step"] == 1
