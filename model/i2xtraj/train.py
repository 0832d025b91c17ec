"""Training: resumable from checkpoints, data-parallel with torch.distributed (gloo).

Single process:   python3 -m i2xtraj train --data DIR --out RUN
Two processes:    python3 -m torch.distributed.run --nproc_per_node 2 -r 1 -t 1 -m i2xtraj train ...
(-r 1 -t 1: Debian torch 1.13 under Python 3.11 fails to parse the default "0" of both.)
Each rank trains on its share of the samples; gradients are averaged by DDP.
A checkpoint (model, optimiser, epoch, step, elapsed time) is written after
every epoch and when the time budget runs out; --resume continues from it.
"""
from __future__ import annotations

import json
import math
import os
import random
import time
from dataclasses import asdict
from pathlib import Path
from typing import Dict, List

import numpy as np
import torch
import torch.distributed as dist
from tqdm import tqdm

from . import augment, data, datasets, losses
from .config import Geometry, Sizes, Switches
from .model import I2XTrajRT, parameter_count

CHECKPOINT = "checkpoint.pt"


def add_arguments(p) -> None:
    p.add_argument("--data", required=True, action="append",
                   help="scene folder, synthetic:N, or a real recording (sind:DIR:H+F, vtp:FILE:H+F[:M_PER_PX]); "
                        "give it several times to train on all of them (their training splits concatenated)")
    p.add_argument("--out", required=True, help="run folder (checkpoint, log)")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--train-fraction", type=float, default=datasets.TRAIN_FRACTION,
                   help="real recordings: the first this fraction of the time trains (1 = the whole recording)")
    p.add_argument("--map", default="", help="SinD: the Lanelet2 .osm map (default: the one in the recording's parent folder)")
    p.add_argument("--data-every", type=int, default=1, help="train on every N-th window of the split (short runs)")
    p.add_argument("--max-minutes", type=float, default=0.0,
                   help="wall-time budget; 0 = none (not reproducible across machines: prefer --max-steps)")
    p.add_argument("--max-steps", type=int, default=0, help="optimiser steps budget; 0 = none (reproducible)")
    p.add_argument("--batch-scenes", type=int, default=4)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--lr-schedule", choices=["constant", "cosine"], default="constant",
                   help="cosine: linear warm-up, then cosine decay to --lr-floor x lr over the whole budget")
    p.add_argument("--warmup-steps", type=int, default=50)
    p.add_argument("--lr-floor", type=float, default=0.02)
    p.add_argument("--schedule-minutes", type=float, default=0.0,
                   help="wall time the cosine spans, counted over resumed runs too; 0 = --max-minutes")
    p.add_argument("--stride", type=int, default=0, help="steps between extra 'now' steps of a window; 0 = its own now only")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--snapshot-steps", type=int, default=0,
                   help="also keep RUN/checkpoint_step<N>.pt at step N (the ablation budget)")
    p.add_argument("--save-minutes", type=float, default=0.0,
                   help="also write RUN/checkpoint.pt every this many minutes inside an epoch (resume skips the batches done)")
    p.add_argument("--init", default="",
                   help="start from another run's checkpoint (weights, optimiser, step and wall time carry over; "
                        "epochs count anew on this --data)")
    p.add_argument("--resume", action="store_true", help="continue from RUN/checkpoint.pt")
    p.add_argument("--no-csi", action="store_true", help="ablation: drop the traffic-light input")
    p.add_argument("--no-map", action="store_true", help="ablation: drop the map")
    p.add_argument("--no-dsa", action="store_true", help="ablation: drop driving-strategy awareness")
    p.add_argument("--sort-modes", action="store_true",
                   help="order each agent's strategy modes by its own score before the mode and spatial attention "
                        "(paper Eq. 8-10)")
    p.add_argument("--basis-degree", type=int, default=0,
                   help="smooth decoder: each mode a Bernstein curve of this degree from the present state (0 = points)")
    p.add_argument("--lane-topology", action="store_true",
                   help="lane graph: predecessor, successor, left and right neighbour in the first 4 slots")
    p.add_argument("--red-line-weight", type=float, default=0.0,
                   help="weight of L_red (losses.py): modes past a stop line while it is red, for agents whose "
                        "ground truth stops (0 = off, the models before issue 16)")
    p.add_argument("--offmap-weight", type=float, default=1.0,
                   help="weight of the off-map loss (distance of the modes to the lanes; pedestrians walk off them: "
                        "on Changchun's last 30 %% the ground truth is 21 %% off the widened lanes)")
    p.add_argument("--t-omega", default="data",
                   help="the light PE period T_Omega in s, or 'data': the longest signal cycle of the training data "
                        f"(at least {Geometry.t_omega_s} s)")
    p.add_argument("--hidden", type=int, default=Sizes.hidden)
    p.add_argument("--t-h", type=int, default=Sizes.t_h, help="history steps (12 for SinD's 12 -> 12)")
    p.add_argument("--t-f", type=int, default=Sizes.t_f, help="future steps")
    p.add_argument("--augment", default="",
                   help="training-time scene augmentation, a comma-separated subset of "
                        f"{','.join(augment.AUGMENTATIONS)} (augment.py: rotate is a no-op for this model's "
                        "frame-free inputs, mirror and scale add data)")
    p.add_argument("--augment-scale-range", type=float, default=0.1,
                   help="scale: the scene (and so every speed) times a factor in [1 - r, 1 + r]")
    p.add_argument("--weight-decay", type=float, default=1e-4, help="AdamW's decoupled weight decay")
    p.add_argument("--val-fraction", type=float, default=0.0,
                   help="early stopping: hold out the last this fraction of each training recording's time "
                        "(windows wholly after the cut; those straddling it are dropped) and keep the "
                        "checkpoint of the lowest validation minFDE as RUN/checkpoint_best.pt (0 = off)")
    p.add_argument("--val-every", type=int, default=100, help="optimiser steps between validation passes")
    p.add_argument("--window-step", type=int, default=0,
                   help="real recordings: steps between training windows' starts (0 = one a second, as evaluation "
                        "cuts them; 1 = every step: each time shift of the recording is a window)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def lr_factor(schedule: str, step: int, progress: float, warmup_steps: int, floor: float) -> float:
    """Multiplier of the base rate at optimiser step `step` (0-based) with `progress` in [0, 1]
    of the budget spent; a budget that is not reached still ends in the decayed tail if stopped late."""
    if schedule == "constant":
        return 1.0
    warm = min(1.0, (step + 1) / warmup_steps) if warmup_steps > 0 else 1.0
    p = min(max(progress, 0.0), 1.0)
    return warm * (floor + (1.0 - floor) * 0.5 * (1.0 + math.cos(math.pi * p)))


def switches_from(args) -> Switches:
    return Switches(csi=not args.no_csi, map=not args.no_map, dsa=not args.no_dsa, sort_modes=args.sort_modes)


def geometry_for(args, split) -> Geometry:
    """The step of the data (real recordings: their own, e.g. VTP-TL at 9 frames is 0.3 s) and
    T_Omega: the longest signal cycle of the training data unless --t-omega gives it."""
    dt = split.scenes[0].dt if split.load_report is not None and split.scenes else Geometry.dt_s
    if args.t_omega == "data":
        cycle = datasets.longest_cycle_s(data_label(args), split)
        t_omega = max(Geometry.t_omega_s, math.ceil(cycle)) if cycle else Geometry.t_omega_s
    else:
        t_omega = float(args.t_omega)
    return Geometry(dt_s=float(dt), t_omega_s=float(t_omega))


def load_checkpoint(path: Path):
    ckpt = torch.load(path, map_location="cpu")
    sizes = Sizes(**ckpt["sizes"])
    geo = Geometry(**ckpt["geometry"])
    sw = Switches(**ckpt["switches"])
    net = I2XTrajRT(sizes, geo, sw)
    net.load_state_dict(ckpt["model"])
    net.eval()
    return net, ckpt


def _state(net, opt, epoch, step, elapsed_s, sizes, geo, sw, args, samples, split, world, batch: int = 0,
           init_from=None) -> dict:
    """batch: batches of the unfinished `epoch` already trained (a stop inside an epoch);
    init_from: the run this one started from (--init), whose steps and time are counted in.
    loader/task/train_fraction: what evaluation checks its data against (evaluate.check_loader)."""
    return {"init_from": init_from, "model": net.state_dict(), "optimizer": opt.state_dict(), "epoch": epoch,
            "batch": batch, "step": step,
            "elapsed_s": elapsed_s, "sizes": asdict(sizes), "geometry": asdict(geo), "switches": asdict(sw),
            "data": data_label(args), "train_samples": len(samples), "train_scenes": len(split.scenes), "world": world,
            "loader": datasets.parse_spec(data_specs(args)[0], args.map).to_dict(),
            "data_specs": data_specs(args),
            "loaders": [datasets.parse_spec(d, args.map).to_dict() for d in data_specs(args)],
            "task": {"t_h": sizes.t_h, "t_f": sizes.t_f, "dt_s": geo.dt_s},
            "train_fraction": args.train_fraction, "load_report": split.load_report,
            "longest_cycle_s": datasets.longest_cycle_s(data_label(args), split),
            "augment": {"names": list(augment.parse_augment(args.augment)), "scale_range": args.augment_scale_range},
            "regularisation": {"weight_decay": args.weight_decay, "hidden": sizes.hidden,
                               "val_fraction": args.val_fraction, "val_every": args.val_every,
                               "window_step": args.window_step},
            "budget": {"max_steps": args.max_steps, "max_minutes": args.max_minutes, "batch_scenes": args.batch_scenes,
                       "seed": args.seed},
            "losses": {"red_line_weight": args.red_line_weight, "offmap_weight": args.offmap_weight}}


def data_specs(args) -> List[str]:
    """--data as a list (argparse's append; a caller may pass one string)."""
    return [str(d) for d in args.data] if isinstance(args.data, (list, tuple)) else [str(args.data)]


def data_label(args) -> str:
    """One spec as given; several joined by " + " (the checkpoint's "data", for display)."""
    return " + ".join(data_specs(args))


def hold_out(scenes: List, fraction: float):
    """(train, validation) by time within each intersection: validation = windows starting at or after
    the last `fraction` of its time span, train = windows ending before it (no window in both)."""
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"--val-fraction {fraction}: expected a value in (0, 1)")
    spans: Dict[str, List[float]] = {}
    for sc in scenes:
        lo, hi = spans.setdefault(sc.intersection_id, [math.inf, -math.inf])
        spans[sc.intersection_id] = [min(lo, float(sc.timestamps[0])), max(hi, float(sc.timestamps[-1]))]
    cut = {k: lo + (1.0 - fraction) * (hi - lo) for k, (lo, hi) in spans.items()}
    train = [sc for sc in scenes if float(sc.timestamps[-1]) < cut[sc.intersection_id]]
    val = [sc for sc in scenes if float(sc.timestamps[0]) >= cut[sc.intersection_id]]
    if not train or not val:
        raise ValueError(f"--val-fraction {fraction}: {len(train)} training and {len(val)} validation windows")
    return train, val


def validation_fde(net, samples: List, batch: int = 16) -> float:
    """Mean over scored agents (full future known) of the best mode's final displacement error (m)."""
    net.eval()
    total, count = 0.0, 0
    with torch.no_grad():
        for i in range(0, len(samples), batch):
            b = data.collate(samples[i:i + batch])
            traj, _ = net(b)
            ok = b["target_mask"][:, -1] > 0
            err = (traj[ok][:, :, -1] - b["target_local"][ok][:, None, -1]).norm(dim=-1).min(dim=1).values
            total += float(err.sum())
            count += int(ok.sum())
    net.train()
    return total / max(count, 1)


def check_task(spec: datasets.LoaderSpec, sizes: Sizes) -> None:
    """A real recording's windows must be the model's task (T_h history + T_f future steps)."""
    if spec.kind in ("sind", "vtp") and (spec.history, spec.future) != (sizes.t_h, sizes.t_f):
        raise ValueError(f"data {spec.kind}:{spec.path}: windows {spec.history}+{spec.future} but the model's "
                         f"task is T_h {sizes.t_h}, T_f {sizes.t_f} (--t-h, --t-f)")


def _distributed() -> tuple[int, int]:
    if "WORLD_SIZE" in os.environ and int(os.environ["WORLD_SIZE"]) > 1:
        if not dist.is_initialized():
            dist.init_process_group("gloo")
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def run(args) -> Dict[str, float]:
    torch.set_num_threads(args.threads)
    rank, world = _distributed()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sizes = Sizes(hidden=args.hidden, t_h=args.t_h, t_f=args.t_f, basis_degree=args.basis_degree,
                  topology_slots=4 if args.lane_topology else 0)
    sw = switches_from(args)
    names = augment.parse_augment(args.augment)  # before any data is read: an unknown name is an error
    for spec in data_specs(args):
        check_task(datasets.parse_spec(spec, args.map), sizes)
    split = datasets.load_training(data_specs(args), every=max(args.data_every, 1),
                                   train_fraction=args.train_fraction, map_path=args.map,
                                   window_step=args.window_step)
    geo = geometry_for(args, split)
    val_scenes = []
    if args.val_fraction > 0:
        train_scenes, val_scenes = hold_out(split.scenes, args.val_fraction)
        split = datasets.Split(split.name, train_scenes, split.load_report)

    start_epoch, start_batch, step, elapsed_before = 0, 0, 0, 0.0
    ckpt_path = out / CHECKPOINT
    ckpt = None
    if args.resume and ckpt_path.exists():
        ckpt = torch.load(ckpt_path, map_location="cpu")
        sizes, geo, sw = Sizes(**ckpt["sizes"]), Geometry(**ckpt["geometry"]), Switches(**ckpt["switches"])
        start_epoch, step, elapsed_before = ckpt["epoch"], ckpt["step"], ckpt["elapsed_s"]
        start_batch = int(ckpt.get("batch", 0))
    elif args.init:
        ckpt = torch.load(args.init, map_location="cpu")
        sizes, geo, sw = Sizes(**ckpt["sizes"]), Geometry(**ckpt["geometry"]), Switches(**ckpt["switches"])
        step, elapsed_before = ckpt["step"], ckpt["elapsed_s"]
    init_from = ckpt.get("init_from") if ckpt is not None and not args.init else None
    if args.init:
        init_from = {"checkpoint": args.init, **{k: ckpt.get(k) for k in ("step", "elapsed_s", "data", "train_scenes",
                                                                          "train_samples", "epoch")}}

    from .evaluate import stop_lines  # evaluate imports this module
    torch.manual_seed(args.seed)  # same initial weights on every rank
    net = I2XTrajRT(sizes, geo, sw)
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    if ckpt is not None:
        net.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
    model = torch.nn.parallel.DistributedDataParallel(net) if world > 1 else net

    samples = data.make_samples(split.scenes, sizes, geo, stride=args.stride)
    mine = samples[rank::world]
    if not mine:
        raise ValueError(f"rank {rank}: no training samples in {data_label(args)}")
    val_samples = data.make_samples(val_scenes, sizes, geo, stride=args.stride) if val_scenes else []
    best = {"fde": math.inf, "step": 0}
    aug = augment.Augmenter(names, sizes, geo, scale_range=args.augment_scale_range) if names else None
    batches_per_epoch = max(1, min(len(samples[r::world]) for r in range(world)) // args.batch_scenes)

    log = open(out / "train_log.jsonl", "a") if rank == 0 else None
    if rank == 0:
        meta = {"event": "start", "samples": len(samples), "scenes": len(split.scenes), "world": world,
                "parameters": parameter_count(net), "resumed_from_epoch": start_epoch if ckpt and not args.init else None,
                "init_from": init_from,
                "switches": asdict(sw), "lr": args.lr, "lr_schedule": args.lr_schedule,
                "batch_scenes": args.batch_scenes, "threads": args.threads, "load_report": split.load_report,
                "augment": list(names), "weight_decay": args.weight_decay, "data": data_specs(args)}
        log.write(json.dumps(meta) + "\n")
        log.flush()
    t0 = time.time()
    last_save = t0
    stop = False
    last = {}
    epoch = start_epoch
    for epoch in range(start_epoch, args.epochs):
        rng = random.Random(args.seed * 1000 + epoch + 7919 * rank)
        order = list(range(len(mine)))
        rng.shuffle(order)
        bar = tqdm(range(batches_per_epoch), desc=f"epoch {epoch + 1}/{args.epochs}", disable=rank != 0 or args.quiet,
                   leave=False)
        sums: Dict[str, float] = {}
        first = start_batch if epoch == start_epoch else 0
        b = first - 1
        for b in bar:
            if b < first:  # trained before the checkpoint this run resumed from
                continue
            if args.lr_schedule != "constant":
                fractions = [step / (args.epochs * batches_per_epoch)]
                if args.max_steps > 0:
                    fractions.append(step / args.max_steps)
                minutes = args.schedule_minutes or args.max_minutes
                if minutes > 0:
                    fractions.append((elapsed_before + time.time() - t0) / 60.0 / minutes)
                progress = torch.tensor([max(fractions)])
                if world > 1:  # one rate on every rank, whatever their clocks say
                    dist.all_reduce(progress, op=dist.ReduceOp.MAX)
                for group in opt.param_groups:
                    group["lr"] = args.lr * lr_factor(args.lr_schedule, step, float(progress), args.warmup_steps,
                                                      args.lr_floor)
            chosen: List[data.Sample] = [mine[i] for i in order[b * args.batch_scenes:(b + 1) * args.batch_scenes]]
            if aug is not None:  # one draw per (seed, rank, step, slot): a resumed run draws the same
                chosen = [aug.apply(smp, aug.draw((args.seed, rank, step, j))) for j, smp in enumerate(chosen)]
            batch = data.collate(chosen)
            traj, logits, slots = model(batch, with_order=True)
            stops = [stop_lines(s, sizes.t_f) for s in chosen] if args.red_line_weight > 0 else None
            parts = losses.total_loss(traj, logits, batch, [s.raster for s in chosen], sw.dsa,
                                      offmap_weight=args.offmap_weight, order=slots,
                                      stops=stops, red_weight=args.red_line_weight)
            opt.zero_grad()
            parts["loss"].backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 5.0)
            opt.step()
            step += 1
            if rank == 0 and args.snapshot_steps and step == args.snapshot_steps:
                torch.save(_state(net, opt, epoch, step, elapsed_before + time.time() - t0, sizes, geo, sw, args,
                                  samples, split, world, init_from=init_from), out / f"checkpoint_step{step}.pt")
            if rank == 0 and val_samples and (step % args.val_every == 0 or step == args.max_steps):
                fde = validation_fde(net, val_samples)
                log.write(json.dumps({"event": "validation", "step": step, "min_fde": round(fde, 5)}) + "\n")
                if fde < best["fde"]:
                    best = {"fde": fde, "step": step}
                    save = _state(net, opt, epoch, step, elapsed_before + time.time() - t0, sizes, geo, sw, args,
                                  samples, split, world, init_from=init_from)
                    save["validation"] = {"min_fde": fde, "step": step, "windows": len(val_scenes),
                                          "fraction": args.val_fraction}
                    torch.save(save, out / "checkpoint_best.pt")
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + float(v)
            bar.set_postfix(loss=f"{float(parts['loss']):.3f}", reg=f"{float(parts['reg']):.3f}",
                            lr=f"{opt.param_groups[0]['lr']:.2e}")
            over = (args.max_minutes > 0 and (time.time() - t0) / 60.0 >= args.max_minutes) or (
                args.max_steps > 0 and step >= args.max_steps)
            flag = torch.tensor([1.0 if over else 0.0])
            if world > 1:
                dist.all_reduce(flag, op=dist.ReduceOp.MAX)  # every rank stops at the same step
            if flag.item() > 0:
                stop = True
                break
            if rank == 0 and args.save_minutes > 0 and time.time() - last_save >= 60.0 * args.save_minutes:
                last_save = time.time()
                save = _state(net, opt, epoch, step, elapsed_before + time.time() - t0, sizes, geo, sw, args,
                              samples, split, world, batch=b + 1, init_from=init_from)
                torch.save(save, ckpt_path.with_suffix(".tmp"))
                os.replace(ckpt_path.with_suffix(".tmp"), ckpt_path)
        done = b + 1
        trained = max(done - first, 1)
        last = {k: v / trained for k, v in sums.items()}
        complete = done == batches_per_epoch
        finished_epoch = epoch + 1 if complete else epoch
        if rank == 0:
            rec = {"event": "epoch", "epoch": epoch + 1, "step": step, "batches": done,
                   "elapsed_s": round(elapsed_before + time.time() - t0, 1), **{k: round(v, 5) for k, v in last.items()}}
            log.write(json.dumps(rec) + "\n")
            log.flush()
            if not args.quiet:
                tqdm.write(json.dumps(rec))
            save = _state(net, opt, finished_epoch, step, elapsed_before + time.time() - t0, sizes, geo, sw, args,
                          samples, split, world, batch=0 if complete else done,
                          init_from=init_from)
            torch.save(save, ckpt_path.with_suffix(".tmp"))
            os.replace(ckpt_path.with_suffix(".tmp"), ckpt_path)
        if stop:
            break
    if world > 1:
        dist.barrier()
    if rank == 0:
        end = {"event": "end", "step": step, "elapsed_s": round(elapsed_before + time.time() - t0, 1)}
        if val_samples:
            end["best_validation"] = {"step": best["step"], "min_fde": round(best["fde"], 5)}
        log.write(json.dumps(end) + "\n")
        log.close()
    return {"step": step, **last}
