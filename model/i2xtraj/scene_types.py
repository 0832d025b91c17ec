"""The shared scene type (sim/i2xsim/scene.py), importable from the model package."""
import pathlib
import sys

_SIM = pathlib.Path(__file__).resolve().parents[2] / "sim"
if str(_SIM) not in sys.path:
    sys.path.insert(0, str(_SIM))

from i2xsim.scene import *  # noqa: E402,F401,F403
from i2xsim.scene import Lane, MapData, Scene  # noqa: E402,F401
