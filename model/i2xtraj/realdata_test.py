"""Real-recording data specs end to end on tiny hand-made recordings: splits,
train fraction, the loader stored in the checkpoint and checked at evaluation,
rejected rows and missing maps reported, the map given by --map."""
import json
from pathlib import Path

import pytest
import torch

from i2xtraj import datasets
from i2xtraj.__main__ import main

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data" / "real"
OSM = SHARED / "sind" / "Chongqing" / "NR_ll2.osm"
TASK = ["--t-h", "4", "--t-f", "6", "--batch-scenes", "2", "--quiet", "--no-csi", "--max-steps", "2"]


def _sind(folder: Path, frames: int = 120, bad_rows: int = 0) -> Path:
    """Five pedestrians walking straight at 1 m/s, 10 Hz; bad_rows extra rows with NaN."""
    folder.mkdir(parents=True)
    rows = ["track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,ax,ay"]
    for p in range(5):
        rows += [f"P{p},{f},{f * 100.1},pedestrian,{0.1 * f - 5},{2.0 * p},1.0,0,0,0" for f in range(frames)]
    rows += [f"P9,{f},{f * 100.1},pedestrian,nan,0,0,0,0,0" for f in range(bad_rows)]
    (folder / "Ped_smoothed_tracks.csv").write_text("\n".join(rows) + "\n")
    return folder


def _vtp(path: Path, frames: int = 400) -> Path:
    rows = [f"{f}\t{a}\t{100 + 2 * f}\t{100 + 40 * a}\t0\t0\t0\t{0 if (f // 150) % 2 else 1}\t{(f % 150) / 30:.3f}"
            for a in range(3) for f in range(frames)]
    path.write_text("\n".join(sorted(rows, key=lambda r: int(r.split()[0]))) + "\n")
    return path


def test_unknown_split_is_an_error_for_every_kind_of_data(tmp_path):
    rec = _sind(tmp_path / "city" / "rec")
    for spec in (f"sind:{rec}:4+6", "synthetic:4", str(Path(__file__).resolve().parents[2] / "sim" / "sample")):
        with pytest.raises(ValueError, match="unknown split 'tset'"):
            datasets.load_split(spec, "tset")


def test_train_fraction_cuts_the_recording_by_time_and_all_takes_every_window(tmp_path):
    spec = f"sind:{_sind(tmp_path / 'city' / 'rec')}:4+6"
    sizes = {s: len(datasets.load_split(spec, s, map_path=str(OSM)).scenes) for s in ("train", "test", "all")}
    # 120 steps, windows of 10 every 10 steps: 8 in the first 84, 3 in the last 36, 12 in all.
    assert sizes == {"train": 8, "test": 3, "all": 12}
    whole = datasets.load_split(spec, "train", train_fraction=1.0, map_path=str(OSM))
    assert len(whole.scenes) == 12 and whole.load_report["steps"] == [0, 120]
    assert datasets.load_split(spec, "test", train_fraction=1.0, map_path=str(OSM)).scenes == []
    with pytest.raises(ValueError, match="train-fraction"):
        datasets.load_split(spec, "train", train_fraction=1.5)


def test_rejected_rows_and_a_missing_map_are_counted(tmp_path, capsys):
    spec = f"sind:{_sind(tmp_path / 'city' / 'rec', bad_rows=7)}:4+6"
    split = datasets.load_split(spec, "all")
    assert split.load_report["rejected"] == {"missing map": 1, "non-finite value": 7, "track lost": 1}
    assert split.load_report["rows_read"] - split.load_report["rows_used"] == 7
    assert split.load_report["map"] is False
    assert "7 input row(s) not used" in capsys.readouterr().err
    given = datasets.load_split(spec, "all", map_path=str(OSM))
    assert given.load_report["map"] is True and "missing map" not in given.load_report["rejected"]


def test_checkpoint_stores_the_loader_and_evaluation_refuses_other_data(tmp_path):
    rec = _sind(tmp_path / "a" / "rec")
    other = _sind(tmp_path / "b" / "rec2")
    run = tmp_path / "run"
    spec = f"sind:{rec}:4+6"
    assert main(["train", "--data", spec, "--out", str(run), "--map", str(OSM), *TASK]) == 0
    ckpt = torch.load(run / "checkpoint.pt", map_location="cpu")
    assert ckpt["loader"]["kind"] == "sind" and ckpt["loader"]["velocity"] == "causal"
    assert (ckpt["loader"]["history"], ckpt["loader"]["future"]) == (4, 6)
    assert ckpt["task"]["t_h"] == 4 and ckpt["train_fraction"] == 0.7 and ckpt["budget"]["max_steps"] == 2
    ev = ["evaluate", "--checkpoint", str(run / "checkpoint.pt"), "--no-robustness", "--quiet", "--map", str(OSM)]
    # Another task than the model's: an error, not nonsense.
    assert main([*ev, "--data", f"sind:{rec}:4+8", "--out", str(tmp_path / "e1")]) == 1
    # Overlapping the training steps of the same recording.
    assert main([*ev, "--data", spec, "--split", "all", "--out", str(tmp_path / "e2")]) == 1
    assert main([*ev, "--data", spec, "--train-fraction", "0.5", "--out", str(tmp_path / "e3")]) == 1
    assert main([*ev, "--data", spec, "--split", "bogus", "--out", str(tmp_path / "e4")]) == 1
    # Its own test split and the whole of another recording are fine.
    assert main([*ev, "--data", spec, "--out", str(tmp_path / "own")]) == 0
    assert main([*ev, "--data", f"sind:{other}:4+6", "--split", "all", "--out", str(tmp_path / "cross")]) == 0
    rep = json.loads((tmp_path / "cross" / "report.json").read_text())
    assert rep["split"] == "all" and rep["load_report"]["steps"] == [0, 120]
    assert {"CV", "CV-velocity", "CV-recorded"} <= set(rep["results"])
    assert rep["ratios"]["CV"]["lo95"] <= rep["ratios"]["CV"]["ratio"] <= rep["ratios"]["CV"]["hi95"]
    # A VTP-TL file under a sind checkpoint is another loader.
    vtp = _vtp(tmp_path / "t.txt")
    assert main(["evaluate", "--checkpoint", str(run / "checkpoint.pt"), "--data", f"vtp:{vtp}:4+6",
                 "--out", str(tmp_path / "e5"), "--no-robustness", "--quiet"]) == 1


def test_vtp_checkpoint_evaluated_without_its_scale_is_an_error(tmp_path, capsys):
    vtp = _vtp(tmp_path / "t.txt")
    run = tmp_path / "run"
    assert main(["train", "--data", f"vtp:{vtp}:4+6:0.1", "--out", str(run), "--no-map", *TASK]) == 0
    assert main(["train", "--data", f"vtp:{vtp}:4+6:0.1", "--out", str(tmp_path / "r2"), "--no-map",
                 *TASK[:-2], "--t-h", "5", "--max-steps", "1"]) == 1  # windows 4+6, model T_h 5
    capsys.readouterr()
    ev = ["evaluate", "--checkpoint", str(run / "checkpoint.pt"), "--no-robustness", "--quiet"]
    assert main([*ev, "--data", f"vtp:{vtp}:4+6", "--out", str(tmp_path / "e1")]) == 1
    assert "scale" in capsys.readouterr().err
    assert main([*ev, "--data", f"vtp:{vtp}:4+6:0.1", "--out", str(tmp_path / "e2")]) == 0


def test_bootstrap_ratio_resamples_whole_tracks():
    from i2xtraj.evaluate import bootstrap_ratio
    # Track a: model 1 vs CV 2 (two windows), track b: model 3 vs CV 3.
    r = bootstrap_ratio(["a", "a", "b"], [0.5, 0.5, 3.0], [1.0, 1.0, 3.0], rounds=2000)
    assert r["ratio"] == pytest.approx(4.0 / 5.0) and r["tracks"] == 2 and r["agents"] == 3
    # Resamples are {a, a}: 0.5, {b, b}: 1.0, or one of each: 0.8.
    assert r["lo95"] == pytest.approx(0.5) and r["hi95"] == pytest.approx(1.0)
    same = bootstrap_ratio(["a", "b"], [1.0, 2.0], [1.0, 2.0])
    assert same["lo95"] == same["ratio"] == same["hi95"] == 1.0
