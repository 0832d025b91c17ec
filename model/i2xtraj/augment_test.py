"""Scene augmentation (augment.py) transforms every input consistently: rotation leaves the
network's inputs and targets unchanged (the model's frame is the agent's own), mirror flips
exactly the lateral features, scale scales speeds and targets; the CV baselines score the same
(rotate, mirror) or s times as far off (scale). Also the train CLI's --augment and several --data."""
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from i2xtraj import augment, baselines, data, datasets
from i2xtraj import preprocess as pp
from i2xtraj import scene_types as st
from i2xtraj.__main__ import main
from i2xtraj.config import Geometry, Sizes

SIND = Path(__file__).resolve().parents[3] / "shared" / "data" / "real" / "sind"
CC = f"sind:{SIND}/Changchun/changchun_pudong_507_009:12+18"
SIZES = Sizes(t_h=12, t_f=18, basis_degree=6, topology_slots=4)
# agent_feat columns that are sines of an angle in the agent's frame (config.AGENT_FEATURES)
AGENT_SIN = [2, 13]
EDGE_SIN = [2, 4]  # sin bearing, sin relative heading (config.EDGE_FEATURES)
TURN_LEFT, TURN_RIGHT = 4 + st.MOVE_LEFT, 4 + st.MOVE_RIGHT


@pytest.fixture(scope="module")
def windows():
    split = datasets.load_split(CC, "train", train_fraction=1.0)
    geo = Geometry(dt_s=split.scenes[0].dt)
    crowded = sorted(split.scenes, key=lambda s: -int(s.valid[:, SIZES.t_h - 1].sum()))[:3]
    return data.make_samples(crowded, SIZES, geo, stride=0), geo


def _rebuild(smp, geo, **transform):
    scene = augment.transform_scene(smp.scene, **transform)
    map_t = pp.build_map(scene, SIZES, geo)
    return pp.build_frame(scene, map_t, SIZES, geo, now=smp.now, n_max=smp.frame["agent_feat"].shape[0]), map_t


def _cv_fde(frame, geo):
    """Mean final displacement error of both CV baselines over the scored agents."""
    ok = frame["target_mask"][:, -1] > 0
    gt = frame["target_map"][ok, -1]
    out = []
    for paths in (baselines.cv(frame, SIZES.t_f, geo.dt_s), baselines.cv_last_displacement(frame, SIZES.t_f)):
        out.append(float(np.linalg.norm(paths[ok, 0, -1] - gt, axis=-1).mean()))
    return np.array(out)


def _rows_sorted(a):  # neighbour edges as a set per agent: equal distances may swap slots
    return np.sort(a.reshape(a.shape[0], -1, a.shape[-1]).round(4), axis=1)


def test_unknown_augmentation_is_an_error(tmp_path):
    assert augment.parse_augment("rotate, mirror,rotate") == ("rotate", "mirror")
    assert augment.parse_augment("none") == ()
    with pytest.raises(ValueError, match="unknown augmentation flip"):
        augment.parse_augment("rotate,flip")
    # The CLI refuses before it reads any data.
    assert main(["train", "--data", "synthetic:2", "--out", str(tmp_path), "--augment", "flip", "--quiet"]) == 1
    assert not (tmp_path / "checkpoint.pt").exists()


def test_rotation_leaves_inputs_targets_and_cv_unchanged(windows):
    samples, geo = windows
    for smp in samples:
        for angle in (0.7, math.pi / 2, 4.0):
            frame, map_t = _rebuild(smp, geo, angle=angle)
            for key in ("agent_feat", "agent_mask", "hist_edge", "target_local", "target_mask", "light_time"):
                np.testing.assert_allclose(frame[key], smp.frame[key], atol=2e-5, err_msg=key)
            for key in ("agent_nbr_edge", "lane_edge"):
                np.testing.assert_allclose(_rows_sorted(frame[key]), _rows_sorted(smp.frame[key]), atol=2e-3,
                                           err_msg=key)
            np.testing.assert_allclose(map_t.inputs["lane_attr"], smp.map_t.inputs["lane_attr"], atol=1e-6)
            # The pose, the only map-frame input, turns by the angle.
            c, s = math.cos(angle), math.sin(angle)
            rel = smp.frame["agent_pose"][:, :2] - smp.map_t.center
            turned = np.stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]], -1) + smp.map_t.center
            np.testing.assert_allclose(frame["agent_pose"][:, :2], turned, atol=1e-3)
            np.testing.assert_allclose(_cv_fde(frame, geo), _cv_fde(smp.frame, geo), rtol=1e-4, atol=1e-5)


def test_mirror_flips_the_lateral_features_and_keeps_cv(windows):
    samples, geo = windows
    for smp in samples:
        frame, map_t = _rebuild(smp, geo, mirror=True)
        f0, f1 = smp.frame["agent_feat"], frame["agent_feat"]
        sign = np.ones(f0.shape[-1], np.float32)
        sign[AGENT_SIN] = -1.0
        np.testing.assert_allclose(f1, f0 * sign, atol=2e-5)
        esign = np.ones(6, np.float32)
        esign[EDGE_SIN] = -1.0
        np.testing.assert_allclose(frame["hist_edge"], smp.frame["hist_edge"] * esign, atol=2e-5)
        np.testing.assert_allclose(frame["target_local"], smp.frame["target_local"] * np.float32([1, -1]), atol=2e-5)
        # Lanes keep their order: left and right turns swap, nothing else.
        a0, a1 = smp.map_t.inputs["lane_attr"], map_t.inputs["lane_attr"]
        swapped = a0.copy()
        swapped[:, [TURN_LEFT, TURN_RIGHT]] = a0[:, [TURN_RIGHT, TURN_LEFT]]
        np.testing.assert_allclose(a1, swapped, atol=1e-6)  # lengths: float rounding
        assert (a0[:, TURN_LEFT] != a0[:, TURN_RIGHT]).any()  # the map has turns: the check can fail
        np.testing.assert_allclose(_cv_fde(frame, geo), _cv_fde(smp.frame, geo), rtol=1e-4, atol=1e-5)


def test_scale_scales_speeds_targets_and_cv_error(windows):
    samples, geo = windows
    s = 1.1
    for smp in samples:
        frame, _ = _rebuild(smp, geo, scale=s)
        moving = smp.frame["agent_feat"][..., 0] > geo.still_speed_mps / geo.speed_scale_mps * 1.2
        np.testing.assert_allclose(frame["agent_feat"][..., 0][moving], s * smp.frame["agent_feat"][..., 0][moving],
                                   rtol=1e-4)
        np.testing.assert_allclose(frame["target_local"], s * smp.frame["target_local"], atol=5e-5)
        np.testing.assert_allclose(_cv_fde(frame, geo), s * _cv_fde(smp.frame, geo), rtol=1e-4)


def test_augmenter_draws_by_key_and_keeps_the_identity(windows):
    samples, geo = windows
    aug = augment.Augmenter(("rotate", "mirror", "scale"), SIZES, geo)
    draws = [aug.draw((0, 0, step, 0)) for step in range(64)]
    assert draws == [aug.draw((0, 0, step, 0)) for step in range(64)]
    assert len(set(draws)) > 20 and any(d[1] for d in draws) and not all(d[1] for d in draws)
    assert aug.apply(samples[0], (0, False, augment.SCALE_BINS // 2)) is samples[0]
    moved = aug.apply(samples[0], (9, True, 0))
    assert moved is not samples[0] and moved.raster is not None
    np.testing.assert_allclose(moved.frame["target_local"][..., 1], -0.9 * samples[0].frame["target_local"][..., 1],
                               atol=5e-5)
    only_rotate = augment.Augmenter(("rotate",), SIZES, geo)
    assert {only_rotate.draw((1, 0, k, 0))[1:] for k in range(32)} == {(False, augment.SCALE_BINS // 2)}


def test_several_data_values_load_concatenate_and_are_recorded(tmp_path):
    out = tmp_path / "run"
    assert main(["train", "--data", "synthetic:4", "--data", "synthetic:3", "--out", str(out), "--max-steps", "2",
                 "--batch-scenes", "2", "--quiet", "--augment", "mirror,scale", "--weight-decay", "0.01"]) == 0
    ckpt = torch.load(out / "checkpoint.pt", map_location="cpu")
    assert ckpt["data_specs"] == ["synthetic:4", "synthetic:3"]
    assert [l["path"] for l in ckpt["loaders"]] == ["4", "3"]
    assert ckpt["train_scenes"] == 4 + 3 and ckpt["data"] == "synthetic:4 + synthetic:3"
    assert ckpt["augment"]["names"] == ["mirror", "scale"] and ckpt["regularisation"]["weight_decay"] == 0.01
    with pytest.raises(ValueError, match="one kind of data"):
        datasets.load_training(["synthetic:2", CC])
    with pytest.raises(ValueError, match="--map"):
        datasets.load_training(["synthetic:2", "synthetic:3"], map_path="x.osm")


def test_early_stopping_holds_out_the_end_of_the_training_time(tmp_path):
    from i2xtraj.train import hold_out
    split = datasets.load_split(CC, "train", train_fraction=1.0)
    train, val = hold_out(split.scenes, 0.2)
    assert max(sc.timestamps[-1] for sc in train) < min(sc.timestamps[0] for sc in val)
    assert 0.1 < len(val) / len(split.scenes) < 0.3 and len(train) + len(val) <= len(split.scenes)
    with pytest.raises(ValueError, match="val-fraction"):
        hold_out(split.scenes, 1.5)
    out = tmp_path / "run"
    assert main(["train", "--data", "synthetic:6", "--out", str(out), "--max-steps", "4", "--batch-scenes", "1",
                 "--quiet", "--val-fraction", "0.5", "--val-every", "2"]) == 1  # synthetic scenes: one time span each
    assert main(["train", "--data", CC, "--t-h", "12", "--t-f", "18", "--no-csi", "--out", str(out), "--max-steps",
                 "4", "--batch-scenes", "4", "--quiet", "--data-every", "8", "--val-fraction", "0.3",
                 "--val-every", "2"]) == 0
    best = torch.load(out / "checkpoint_best.pt", map_location="cpu")
    assert best["validation"]["step"] in (2, 4) and best["validation"]["windows"] > 0
    events = [l for l in (out / "train_log.jsonl").read_text().splitlines() if '"validation"' in l]
    assert len(events) == 2


def test_window_step_cuts_denser_training_windows_inside_the_split():
    one = datasets.load_split(CC, "train")
    dense = datasets.load_split(CC, "train", window_step=2)
    assert 4 * len(one.scenes) < len(dense.scenes) < 6 * len(one.scenes)  # windows without agents are dropped
    boundary = one.load_report["steps"][1]
    starts = [int(sc.scene_id.rsplit("@", 1)[1]) for sc in dense.scenes]
    assert starts == sorted(starts) and all(s % 2 == 0 for s in starts)
    assert max(starts) + SIZES.t_h + SIZES.t_f <= boundary  # no window reaches the test steps
    assert len(datasets.load_training([CC], window_step=2).scenes) == len(dense.scenes)
