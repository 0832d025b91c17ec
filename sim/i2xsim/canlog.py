"""The signal controller's CAN traffic as a candump log (`(ts) can0 ID#DATA`),
frames laid out by io/signal_controller.dbc: every 100 ms one CTRL_HEARTBEAT,
then one SG_STATE per signal group, 0.25 ms apart as on a 500 kbit/s bus. The
CAN FD variant sends the groups eight to an SG_STATE_FD frame (`ID##0DATA`)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterator, List, Optional

import can

from . import dbc
from .intersections import group_id
from .signals import SignalSchedule

FRAME_SPACING_S = 0.00025
CONTROLLER_MODE_NORMAL = 1
MOVEMENT_OF_KIND = {"S": 1, "L": 2, "R": 3, "P": 5, "B": 6}


@dataclass
class Frame:
    timestamp: float
    frame_id: int
    data: bytes
    is_fd: bool = False


FD_SLOTS = 8


def controller_frames(schedule: SignalSchedule, first_tenths: int, n_steps: int,
                      start_epoch: float, database: Optional[dbc.Database] = None,
                      fd: bool = False) -> List[Frame]:
    """Frames for the steps first_tenths .. first_tenths + n_steps - 1 of the
    program; step k is sent at start_epoch + k * 0.1 s, aligned with the tracks."""
    db = database or dbc.load(dbc.default_dbc_path())
    heartbeat, state = db.messages["CTRL_HEARTBEAT"], db.messages["SG_STATE"]
    state_fd = db.messages["SG_STATE_FD"]
    frames = []
    for k in range(n_steps):
        tenths = first_tenths + k
        t = start_epoch + k * 0.1
        payload = heartbeat.encode({
            "alive_counter": (first_tenths + k) % 256,
            "controller_mode": CONTROLLER_MODE_NORMAL,
            "num_groups": len(schedule.groups),
            "cycle_time": schedule.cycle_position(tenths) / 10.0,
        })
        payload = payload[:7] + bytes([dbc.crc8_sae_j1850(payload[:7])])
        frames.append(Frame(t, heartbeat.frame_id, payload))
        values = []
        for g in schedule.groups:
            event, left = schedule.event(g, tenths)
            # A fixed-time program knows its end exactly: min = likely = max.
            values.append({"group_id": group_id(g), "event_state": event,
                           "movement": MOVEMENT_OF_KIND[g[1]], "likely_end": left / 10.0,
                           "min_end": left / 10.0, "max_end": left / 10.0})
        if not fd:
            for n, v in enumerate(values, 1):
                frames.append(Frame(t + n * FRAME_SPACING_S, state.frame_id, state.encode(v)))
            continue
        for n, first in enumerate(range(0, len(values), FD_SLOTS), 1):
            packed = {f"{name}_{slot}": value
                      for slot, v in enumerate(values[first:first + FD_SLOTS])
                      for name, value in v.items()}
            frames.append(Frame(t + n * FRAME_SPACING_S, state_fd.frame_id,
                                state_fd.encode(packed), is_fd=True))
    return frames


def write(frames: List[Frame], path: Path, channel: str = "can0") -> None:
    with open(path, "w") as f:
        for fr in frames:
            sep = "##0" if fr.is_fd else "#"
            f.write(f"({fr.timestamp:.6f}) {channel} {fr.frame_id:03X}{sep}{fr.data.hex().upper()}\n")


def read(path: Path) -> Iterator[Frame]:
    with can.CanutilsLogReader(str(path)) as reader:
        for msg in reader:
            yield Frame(msg.timestamp, msg.arbitration_id, bytes(msg.data), msg.is_fd)


def decode(frames, database: Optional[dbc.Database] = None) -> Iterator[Dict]:
    """Decoded signals of each frame, with 'name' and 'timestamp' added. An
    SG_STATE_FD frame is split into one SG_STATE-like dict per used slot."""
    db = database or dbc.load(dbc.default_dbc_path())
    for fr in frames:
        msg = db.by_id(fr.frame_id)
        values = msg.decode(fr.data)
        if msg.name != "SG_STATE_FD":
            values.update(name=msg.name, timestamp=fr.timestamp)
            yield values
            continue
        for slot in range(FD_SLOTS):
            group = {name[:-2]: v for name, v in values.items() if name.endswith(f"_{slot}")}
            if group["group_id"] != 0:  # 0 marks an empty slot
                group.update(name="SG_STATE", timestamp=fr.timestamp)
                yield group
