"""The full calibration reproduces the committed quant_params.json byte for byte (slow, quant)."""
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / "models" / "i2xtraj-rt"


def test_full_calibration_reproduces_the_committed_file(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    subprocess.run([sys.executable, "-m", "quant.calibrate", "--model-dir", str(MODEL), "--out-dir", str(tmp_path),
                    "--no-report"], check=True, cwd=REPO, env=env)
    assert (tmp_path / "quant_params.json").read_bytes() == (MODEL / "quant_params.json").read_bytes()
