import os
import sys
from pathlib import Path

SIM_DIR = Path(__file__).resolve().parents[1]
REPO_DIR = SIM_DIR.parent
sys.path.insert(0, str(SIM_DIR))
SAMPLE_DIR = SIM_DIR / "sample"
SHARED_DATA = Path(os.environ.get("I2X_SHARED_DATA", REPO_DIR.parent / "shared" / "data" / "real"))
