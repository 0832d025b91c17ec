"""The dense bench scenes: one busy junction, as many agents present as the model size holds.

The golden scenes (models/i2xtraj-rt/golden) are the test split's sparsest windows (3-18
agents), so a bench on them at N = 256 times mostly padding rows, which the integer GATv2
skips and the float one does not. These scenes are made the way model/i2xtraj/export.py
makes a golden scene (raw scene written and read back, preprocess.build_map / build_frame at
the model's sizes, inputs in the golden-file layout), from one real SUMO recording at peak
demand (i2xsim.simulate, DEMAND "peak"): the large junction, 180 s of warm-up so the queues
have built up, then one 50 + 50 step window. It has 240-257 agents (vehicles and pedestrians)
within the sensor's 100 m at every step, so no window is combined with another: at each size
N, build_frame keeps the N agents nearest the centre (its rule beyond N_max), so every size's
scene is full. No outputs are stored (nothing checks them; the golden tests keep their scenes).

  /usr/bin/python3 bench/dense_scene.py --out build/host-native/bench/dense_scenes

writes OUT/dense_<N>/ for every --sizes N (default: the host profiles' 16 64 128 256) and
OUT/raw/ (the raw scene). The same flags give the same bytes (SUMO and the
preprocessing are deterministic); about 15 s. cmake --build ... --target bench_dense_scenes
runs it into the build tree, where the benchmarks look (bench/i2xtraj_scene.h).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "model"), str(REPO / "sim")]

import numpy as np  # noqa: E402
import torch  # noqa: E402

from i2xsim import simulate, slicing  # noqa: E402
from i2xsim.intersections import make_intersection  # noqa: E402
from i2xtraj import data, export, ort  # noqa: E402
from i2xtraj import preprocess as pp  # noqa: E402
from i2xtraj.config import Geometry, Sizes  # noqa: E402

MODEL_DIR = REPO / "models" / "i2xtraj-rt"


def model_sizes(model_dir: Path):
    """The committed model's preprocessing sizes and constants (its checkpoint, as the exporter)."""
    ckpt = torch.load(model_dir / export.WEIGHTS_FILE, map_location="cpu")
    return Sizes(**ckpt["sizes"]), Geometry(**ckpt["geometry"])


def simulate_window(geometry: str, variant: int, site_seed: int, sumo_seed: int, warmup_s: float):
    """One 50 + 50 step window of a peak-demand recording, starting at the first recorded step."""
    history, future = slicing.TASKS["50+50"]
    inter = make_intersection(geometry, variant, site_seed)
    with tempfile.TemporaryDirectory(prefix="i2x_dense_") as work:
        rec = simulate.run(inter, Path(work), "peak", sumo_seed, (history + future + 1) * simulate.DT,
                           warmup_s=warmup_s)
    rec.scene.scene_id = f"bench_dense_{inter.intersection_id}_peak_s{sumo_seed}"
    return slicing.window(rec.scene, 0, history, future)


def write_size(raw, sizes: Sizes, geo: Geometry, n: int, out: Path, command: str) -> dict:
    """The graph inputs of the raw scene at N_max = n, rows trimmed to the present agents."""
    map_t = pp.build_map(raw, sizes, geo)
    frame = pp.build_frame(raw, map_t, sizes, geo, n_max=n)
    inputs = data.graph_inputs(frame, map_t.inputs)
    rows = int(frame["meta_exists"].sum())
    sub = out / f"dense_{n}"
    ort.write_tensors(sub, export._trim(inputs, n, rows), "inputs.json", prefix="in_")
    info = {"folder": sub.name, "scene_id": raw.scene_id, "intersection_id": raw.intersection_id,
            "geometry": raw.geometry, "now_step": raw.history_steps - 1, "n_max": n, "agents": rows,
            "agents_cut": int(frame["meta_agents_cut"]), "stored_rows": rows,
            "agents_in_window": int(raw.valid[:, raw.history_steps - 1].sum()),
            "made_by": command, "outputs": "none (a bench scene, not a golden one)"}
    (sub / "info.json").write_text(json.dumps(info, indent=1))
    return info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--sizes", type=int, nargs="+", default=[16, 64, 128, 256])
    ap.add_argument("--geometry", default="large")
    ap.add_argument("--variant", type=int, default=0)
    ap.add_argument("--site-seed", type=int, default=1, help="intersection seed (build_dataset's --seed)")
    ap.add_argument("--sumo-seed", type=int, default=12345)
    ap.add_argument("--warmup", type=float, default=180.0, help="seconds before the window (queues build up)")
    ap.add_argument("--model-dir", default=str(MODEL_DIR))
    args = ap.parse_args(argv)
    out = Path(args.out)
    sizes, geo = model_sizes(Path(args.model_dir))
    window = simulate_window(args.geometry, args.variant, args.site_seed, args.sumo_seed, args.warmup)
    # As export.write_golden: the tensors come from exactly what the raw files hold.
    raw_dir = out / "raw"
    raw_dir.mkdir(parents=True, exist_ok=True)
    export.write_map_json(window.map, raw_dir / "map.json")
    export.write_scene_json(window, raw_dir, "map.json")
    raw = export.read_scene(raw_dir)
    command = "/usr/bin/python3 bench/dense_scene.py " + " ".join(argv if argv is not None else sys.argv[1:])
    for n in args.sizes:
        info = write_size(raw, sizes, geo, n, out, command)
        print(f"{out / info['folder']}: {info['agents']} agents of {info['agents_in_window']} present "
              f"({info['agents_cut']} farther ones cut)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
