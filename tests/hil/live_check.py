"""Host side of the HIL live runs (tests/hil/hil_live.sh).

  live_check.py slice RECORDING START_S SECONDS OUT_DIR
      tracks.csv and can.log of [start, start + seconds) of a recording.
  live_check.py faults CAN_LOG OUT_LOG OUT_JSON
      the log with the controller silent for 2 s, a burst of corrupt frames and
      CAN error frames; OUT_JSON says what was injected.
  live_check.py retime RECEIVED_LOG FIRST_S OUT_LOG
      candump -L of what arrived in the VM, put on the recording's clock the
      way `i2x-rsu live --recording-clock` does (first frame = FIRST_S).
  live_check.py compare WORK_DIR [--faults FAULTS_JSON]
      live capture/stats against replay of the tracks with the received frames
      (must be equal) and against replay of the recording's own log (reported).

Frame times are integers (microseconds) everywhere, as both readers see them.
"""
import argparse
import csv
import json
import re
import subprocess
import sys
from pathlib import Path

TOLERANCE = 1e-4  # metres (and seconds) for float fields
LINE = re.compile(r"^\((\d+)\.(\d{6})\) (\S+) (\S+)$")


def read_log(path):
    """[(time_us, frame text)] of a candump -L log."""
    frames = []
    for line in Path(path).read_text().splitlines():
        m = LINE.match(line.strip())
        if not m:
            sys.exit(f"{path}: not a candump -L line: {line!r}")
        frames.append((int(m[1]) * 1_000_000 + int(m[2]), m[4]))
    return frames


def write_log(path, frames):
    with open(path, "w") as out:
        for t, frame in frames:
            out.write(f"({t // 1_000_000}.{t % 1_000_000:06d}) can0 {frame}\n")


def us(seconds):
    return round(seconds * 1e6)


def cmd_slice(a):
    rec = Path(a.recording)
    tracks = rec / "tracks_observed.csv"
    if not tracks.exists():
        tracks = rec / "tracks.csv"
    lo, hi = us(a.start), us(a.start + a.seconds)
    out = Path(a.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(tracks) as f, open(out / "tracks.csv", "w", newline="") as g:
        rows = csv.reader(f)
        w = csv.writer(g, lineterminator="\n")
        w.writerow(next(rows))
        kept = [r for r in rows if lo <= us(float(r[1])) < hi]
        w.writerows(kept)
    frames = [(t, fr) for t, fr in read_log(rec / "can.log") if lo <= t < hi]
    if not kept or not frames or frames[0][0] != us(float(kept[0][1])):
        sys.exit("slice: the log must start on the first track frame's timestamp")
    write_log(out / "can.log", frames)
    print(f"slice: {len(kept)} track rows, {len(frames)} frames from {rec.name}")


def cmd_faults(a):
    frames = read_log(a.can_log)
    t0 = frames[0][0]
    silence = (t0 + 1_000_000, t0 + 3_000_000)
    burst_at, errors_at = t0 + 3_250_000, t0 + 3_550_000
    kept = [(t, f) for t, f in frames if not silence[0] <= t < silence[1]]
    heartbeat = next(f for t, f in frames if f.startswith("2FF#"))
    hb = bytes.fromhex(heartbeat[4:])
    bad_crc = hb[:7] + bytes([(hb[7] ^ 0x5A)])
    corrupt = (
        ["300#0113"] * 10  # DLC 2: wrong length
        + ["2FF#" + bad_crc.hex().upper()] * 5  # heartbeat with a wrong CRC
        + ["300#2113640064006400"] * 5  # group 33: outside the DBC's [1|32]
    )
    injected = [(burst_at + 200 * i, f) for i, f in enumerate(corrupt)]
    # Error frames: CAN_ERR_FLAG | CAN_ERR_CRTL, controller problems in data[1].
    injected += [(errors_at + 200 * i, "20000004#0004000000000000") for i in range(5)]
    out = sorted(kept + injected, key=lambda x: x[0])
    write_log(a.out_log, out)
    spec = {
        "silence_us": silence,
        "wrong_length": 10,
        "bad_crc": 5,
        "out_of_range": 5,
        "error_frame": 5,
        "burst_us": burst_at,
        "errors_us": errors_at,
    }
    Path(a.out_json).write_text(json.dumps(spec, indent=1) + "\n")
    print(f"faults: {len(frames) - len(kept)} frames silenced, {len(injected)} injected")


def cmd_retime(a):
    frames = read_log(a.received_log)
    if not frames:
        sys.exit("retime: nothing was received")
    first = us(a.first_s)
    write_log(a.out_log, [(first + t - frames[0][0], f) for t, f in frames])


def payload_records(inspect, capture):
    lines = subprocess.run(inspect + ["payload", str(capture)], capture_output=True, text=True,
                           check=True).stdout.splitlines()
    summary = json.loads(lines[-1])["summary"]
    if summary["rejected"] or summary["truncated_tail"]:
        sys.exit(f"{capture}: {summary}")
    return [json.loads(line) for line in lines[:-1]]


def differences(a, b, path="", out=None, limit=10):
    """Paths where a and b differ: ints and strings exactly, floats to TOLERANCE."""
    out = [] if out is None else out
    if len(out) >= limit:
        return out
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            out.append(f"{path}: keys {sorted(a.keys() ^ b.keys())}")
        for k in a.keys() & b.keys():
            differences(a[k], b[k], f"{path}.{k}", out, limit)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: length {len(a)} != {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            differences(x, y, f"{path}[{i}]", out, limit)
    elif isinstance(a, float) or isinstance(b, float):
        if abs(a - b) > TOLERANCE:
            out.append(f"{path}: {a} != {b}")
    elif a != b:
        out.append(f"{path}: {a!r} != {b!r}")
    return out


def max_point_error(live, ref):
    """Largest distance between the same agent's same mode point, and cycles compared."""
    worst, cycles = 0.0, set()
    ref_by_key = {(r["cycle"], r["fragment_index"]): r for r in ref}
    for r in live:
        other = ref_by_key.get((r["cycle"], r["fragment_index"]))
        if not other:
            continue
        cycles.add(r["cycle"])
        agents = {x["track_id"]: x for x in other["agents"]}
        for ag in r["agents"]:
            o = agents.get(ag["track_id"])
            if not o:
                continue
            for m, n in zip(ag["modes"], o["modes"]):
                for p, q in zip(m["points"], n["points"]):
                    worst = max(worst, abs(p[0] - q[0]), abs(p[1] - q[1]))
    return worst, len(cycles)


def replay(work, rsu, log, name):
    cap, stats = work / f"{name}.cap", work / f"{name}_stats.json"
    args = (work / "payload/rsu_args").read_text().split()
    subprocess.run(rsu + ["replay"] + args +
                   ["--tracks", str(work / "payload/tracks.csv"), "--can", str(log),
                    "--profile", str(work / "payload/board.toml"),
                    "--dbc", str(work / "payload/signal_controller.dbc"),
                    "--capture", str(cap), "--stats-json", str(stats), "--quiet"],
                   check=True, stdout=subprocess.DEVNULL, cwd=work / "payload")
    return cap, json.loads(stats.read_text())


def cmd_compare(a):
    work = Path(a.work)
    res, sent_log = work / "result", work / "payload/can.log"
    problems = []
    rsu, inspect = a.rsu.split(), a.inspect.split()

    # 1. What arrived over vcan0 is the log, frame for frame.
    sent = [f for _, f in read_log(sent_log)]
    received = read_log(res / "received.log")
    if [f for _, f in received] != sent:
        problems.append(f"vcan0 carried {len(received)} frames, the log has {len(sent)} "
                        "(or a different order)")
    sent_times = [t for t, _ in read_log(sent_log)]
    jitter = [(rt - received[0][0]) - (st - sent_times[0])
              for (rt, _), st in zip(received, sent_times)] or [0]
    rows = list(csv.reader(open(work / "payload/tracks.csv")))[1:]
    times = sorted({us(float(row[1])) for row in rows})
    first_s = float(rows[0][1])
    retimed = work / "received_retimed.log"
    cmd_retime(argparse.Namespace(received_log=res / "received.log", first_s=first_s,
                                  out_log=retimed))

    # 2. Live equals replay of the same tracks with the frames as they arrived.
    live_stats = json.loads((res / "live_stats.json").read_text())
    live = payload_records(inspect, res / "live.cap")
    same_cap, same_stats = replay(work, rsu, retimed, "replay_received")
    same = payload_records(inspect, same_cap)
    tracks_cycles = len(times)
    if live_stats["cycles"] != tracks_cycles or same_stats["cycles"] != tracks_cycles:
        problems.append(f"cycles: live {live_stats['cycles']}, replay {same_stats['cycles']}, "
                        f"track frames {tracks_cycles}")
    if len(live) != len(same):
        problems.append(f"live sent {len(live)} fragments, replay {len(same)}")
    diffs = []
    for r, s in zip(live, same):
        diffs += differences(r, s, f"record {r['record']}", limit=10 - len(diffs))
    if diffs:
        problems.append("live != replay of what arrived: " + "; ".join(diffs))
    for key in ("signal",):
        if live_stats["inputs"][key] != same_stats["inputs"][key]:
            problems.append(f"inputs.{key}: live {live_stats['inputs'][key]} != replay "
                            f"{same_stats['inputs'][key]}")
    live_rej = {k: v for k, v in live_stats["inputs"]["rejected"].items()
                if not k.startswith("socketcan_")}
    same_rej = {k: v for k, v in same_stats["inputs"]["rejected"].items()
                if k in live_rej}
    if live_rej != same_rej:
        problems.append(f"rejected: live {live_rej} != replay {same_rej}")
    for k, v in live_stats["inputs"]["rejected"].items():
        if k.startswith("socketcan_") and v:
            problems.append(f"live {k} = {v}")
    if live_stats["predictor"] != same_stats["predictor"]:
        problems.append(f"predictor: live {live_stats['predictor']}, replay "
                        f"{same_stats['predictor']}")
    # The numeric path asked for (hil_live.sh NUMERIC) is the one that ran.
    args = (work / "payload/rsu_args").read_text().split()
    if "--numeric" in args:
        want = args[args.index("--numeric") + 1]
        if live_stats.get("numeric") != want or same_stats.get("numeric") != want:
            problems.append(f"numeric: asked {want}, live {live_stats.get('numeric')}, replay "
                            f"{same_stats.get('numeric')}")
        if live_stats["model_cycles"] != live_stats["cycles"]:
            problems.append(f"live: {live_stats['model_cycles']} of {live_stats['cycles']} "
                            "cycles ran the model")

    # 3. Beside replay of the recording's own log (its times, not the VM's).
    rec_cap, rec_stats = replay(work, rsu, sent_log, "replay_recording")
    rec = payload_records(inspect, rec_cap)
    worst, compared = max_point_error(live, rec)
    signal_cycles = sum(1 for r, s in zip(live, rec) if r["signal"] != s["signal"])

    # 4. Faults: staleness during the silence, every corrupt frame counted, recovery.
    faults = ""
    if a.faults:
        spec = json.loads(Path(a.faults).read_text())
        rej = live_stats["inputs"]["rejected"]
        for cause in ("wrong_length", "bad_crc", "out_of_range", "error_frame"):
            if rej.get(cause) != spec[cause]:
                problems.append(f"rejected {cause}: {rej.get(cause)}, injected {spec[cause]}")
        sil_lo, sil_hi = spec["silence_us"]  # the crafted log starts on the first track time
        # The controller is alive at the frames the DBC codec accepts (the host's
        # i2x-inspect decodes the received log): the first heartbeat after the
        # silence fails its alive counter, a corrupt frame says nothing.
        times_us = [t for t, _ in read_log(retimed)]
        dbc = work / "payload/signal_controller.dbc"
        decoded = subprocess.run(inspect + ["can", "--dbc", str(dbc), str(retimed)],
                                 capture_output=True, text=True, check=True).stdout.splitlines()
        decoded = decoded[:-1]  # the summary line
        arrived = [times_us[d["line"] - 1] for d in map(json.loads, decoded) if "error" not in d]
        cycles = {}
        for r in live:
            cycles.setdefault(r["cycle"], r)
        stale_cycles = 0
        for idx, t in enumerate(times):
            r = cycles.get(idx)
            if r is None:
                problems.append(f"cycle {idx} sent nothing")
                continue
            last = max((x for x in arrived if x <= t), default=None)
            age_us = t - last if last is not None else None
            expect_stale = age_us is None or age_us > 300_000
            sig = r["signal"]
            if sig["controller_stale"] != expect_stale:
                problems.append(f"cycle {idx}: controller_stale {sig['controller_stale']}, "
                                f"last accepted frame {age_us} us before")
            if expect_stale and sil_lo <= t < sil_hi + 300_000:
                stale_cycles += 1
                if sig["age_ms"] != age_us // 1000:
                    problems.append(f"cycle {idx}: age_ms {sig['age_ms']}, expected "
                                    f"{age_us // 1000}")
                if any(g["color"] != 0 for g in sig["groups"]):
                    problems.append(f"cycle {idx}: a stale controller still shows colours")
        want = sum(1 for t in times if sil_lo + 300_000 < t < sil_hi)
        if stale_cycles < want:
            problems.append(f"{stale_cycles} stale cycles in the silence, expected >= {want}")
        after = [cycles[i]["signal"]["controller_stale"] for i, t in enumerate(times)
                 if t >= sil_hi + 300_000 and i in cycles]
        if not after or any(after):
            problems.append("the controller was not alive again after the silence")
        faults = (f"; faults: {stale_cycles} cycles stale in the 2 s silence (age_ms checked), "
                  f"recovered; rejected wrong_length {rej.get('wrong_length')} bad_crc "
                  f"{rej.get('bad_crc')} out_of_range {rej.get('out_of_range')} error_frame "
                  f"{rej.get('error_frame')}")
    late = live_stats["inputs"]
    period_ms = int(re.search(r"^period_ms *= *(\d+)", (work / "payload/board.toml").read_text(),
                              re.M)[1])
    spacing_ms = (times[1] - times[0]) // 1000 if len(times) > 1 else period_ms
    # 10 Hz held: cycles tick on an absolute schedule, so a wake-up the shared
    # host delays (TCG) costs that tick only. Held means the typical tick is
    # on time and the last one too (no drift); every late one is reported. A VM
    # profile slower than the recording (a model at TCG speed) cannot keep the
    # pace: then the comparison above still holds and the pace is reported.
    ticks = late["ticks_late_ms"]
    if period_ms <= spacing_ms and (ticks["p50"] > period_ms / 2 or ticks["last"] > period_ms):
        problems.append(f"cycles fell behind the 10 Hz schedule: ticks late p50 "
                        f"{ticks['p50']:.1f} ms, last {ticks['last']:.1f} ms")

    timing = json.loads((res / "timing.json").read_text())
    print(f"hil_live: {live_stats['cycles']} cycles ({live_stats['predictor']}, numeric "
          f"{live_stats.get('numeric')}), {len(live)} "
          f"fragments, {len(received)} frames over vcan0 (arrival vs log {min(jitter)}..{max(jitter)}"
          f" us), live == replay of what arrived; beside the recording's log: max point "
          f"difference {worst:.2e} m over {compared} cycles, signal state differs in "
          f"{signal_cycles} fragments; ticks late p50 {ticks['p50']:.1f} ms, max {ticks['max']:.1f} ms "
          f"({late['ticks_late_over_period']} over a period); "
          f"VM wall {timing['wall_s']} s{faults}")
    if problems:
        sys.exit("hil_live FAILED:\n  " + "\n  ".join(problems[:20]))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("slice")
    s.add_argument("recording")
    s.add_argument("start", type=float)
    s.add_argument("seconds", type=float)
    s.add_argument("out_dir")
    f = sub.add_parser("faults")
    f.add_argument("can_log")
    f.add_argument("out_log")
    f.add_argument("out_json")
    r = sub.add_parser("retime")
    r.add_argument("received_log")
    r.add_argument("first_s", type=float)
    r.add_argument("out_log")
    c = sub.add_parser("compare")
    c.add_argument("work")
    c.add_argument("--rsu", required=True, help="host i2x-rsu command")
    c.add_argument("--inspect", required=True, help="host i2x-inspect command")
    c.add_argument("--faults")
    a = p.parse_args()
    {"slice": cmd_slice, "faults": cmd_faults, "retime": cmd_retime, "compare": cmd_compare}[a.cmd](a)


if __name__ == "__main__":
    main()
