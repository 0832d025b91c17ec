"""Shared fixtures: the committed SUMO sample (sim/sample) as training samples."""
from pathlib import Path

import pytest
import torch

from i2xtraj import data, datasets
from i2xtraj.config import Geometry, Sizes

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sim" / "sample"

torch.set_num_threads(1)


@pytest.fixture(scope="session")
def sample_train():
    split = datasets.load_split(str(SAMPLE), "train")
    return data.make_samples(split.scenes[::6], Sizes(), Geometry())
