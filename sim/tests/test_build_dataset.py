"""End to end (slow): the dataset command builds (sparse to peak demand, every
recording checked against the data contract), splits and reads back."""
import json

from i2xsim import build_dataset, dataset
from i2xsim.intersections import GEOMETRIES


def test_small_dataset_builds_and_reads_back(tmp_path):
    out = tmp_path / "ds"
    assert build_dataset.main(["--seed", "2", "--out", str(out), "--variants", "2",
                               "--duration", "20", "--warmup", "40", "--jobs", "1", "--check", "--observe"]) == 0
    summary = json.loads((out / "dataset.json").read_text())
    assert len(summary["recordings"]) == len(GEOMETRIES) * 2 * 3
    assert [row["geometry"] for row in summary["geometries"]] == GEOMETRIES
    splits = json.loads((out / "splits.json").read_text())
    assert splits["held_out_intersections"] == [f"{g}_1" for g in GEOMETRIES]
    test_sites = {s.intersection_id for s in dataset.load_split(out, "test", "12+12")}
    train_sites = {s.intersection_id for s in dataset.load_split(out, "train", "12+12")}
    assert test_sites == set(splits["held_out_intersections"])
    assert train_sites == {f"{g}_0" for g in GEOMETRIES}
    observed = next(dataset.load_split(out, "train", "12+12", observed=True))
    assert observed.num_steps == 24
