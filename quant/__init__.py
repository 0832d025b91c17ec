"""Post-training calibration for the fixed-point model (see quant/README.md)."""
import pathlib
import sys

# The model package (model/i2xtraj) is imported read-only: preprocessing, metrics, golden files.
_MODEL = pathlib.Path(__file__).resolve().parents[1] / "model"
if str(_MODEL) not in sys.path:
    sys.path.insert(0, str(_MODEL))
