"""A small reader for the DBC subset io/signal_controller.dbc uses (BO_, SG_ with
Intel byte order, VAL_), with encode and decode of frames. Debian has no
cantools package; python3-can reads and writes the logs, this reads the layout."""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict

_MESSAGE = re.compile(r"^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+(\w+)")
_SIGNAL = re.compile(
    r"^\s*SG_\s+(\w+)\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*\(([^,]+),([^)]+)\)\s*\[([^|]+)\|([^\]]+)\]")
_VALUES = re.compile(r"^VAL_\s+(\d+)\s+(\w+)\s+(.*);")


class DbcError(ValueError):
    pass


@dataclass
class Signal:
    name: str
    start_bit: int
    length: int
    little_endian: bool
    signed: bool
    scale: float
    offset: float
    minimum: float
    maximum: float
    choices: Dict[int, str] = field(default_factory=dict)

    def raw_of(self, value: float) -> int:
        raw = round((value - self.offset) / self.scale)
        lo, hi = (-(1 << (self.length - 1)), (1 << (self.length - 1)) - 1) if self.signed \
            else (0, (1 << self.length) - 1)
        if not lo <= raw <= hi:
            raise DbcError(f"{self.name}: value {value} does not fit {self.length} bits")
        return raw & ((1 << self.length) - 1)

    def value_of(self, raw: int) -> float:
        if self.signed and raw & (1 << (self.length - 1)):
            raw -= 1 << self.length
        return raw * self.scale + self.offset


@dataclass
class Message:
    frame_id: int
    name: str
    length: int
    sender: str
    signals: Dict[str, Signal] = field(default_factory=dict)

    def encode(self, values: Dict[str, float]) -> bytes:
        """Frame bytes from physical values; a signal not given is 0 raw."""
        unknown = set(values) - set(self.signals)
        if unknown:
            raise DbcError(f"{self.name}: no signal {sorted(unknown)}")
        word = 0
        for name, value in values.items():
            sig = self.signals[name]
            word |= sig.raw_of(value) << sig.start_bit
        return word.to_bytes(self.length, "little")

    def decode(self, data: bytes) -> Dict[str, float]:
        if len(data) != self.length:
            raise DbcError(f"{self.name}: {len(data)} bytes, DBC says {self.length}")
        word = int.from_bytes(data, "little")
        return {name: sig.value_of((word >> sig.start_bit) & ((1 << sig.length) - 1))
                for name, sig in self.signals.items()}


@dataclass
class Database:
    messages: Dict[str, Message]

    def by_id(self, frame_id: int) -> Message:
        for m in self.messages.values():
            if m.frame_id == frame_id:
                return m
        raise DbcError(f"no message with id {frame_id:#x}")


def parse(text: str) -> Database:
    messages: Dict[str, Message] = {}
    by_id: Dict[int, Message] = {}
    current: Message | None = None
    for number, line in enumerate(text.splitlines(), 1):
        if m := _MESSAGE.match(line):
            current = Message(int(m.group(1)), m.group(2), int(m.group(3)), m.group(4))
            messages[current.name] = current
            by_id[current.frame_id] = current
        elif m := _SIGNAL.match(line):
            if current is None:
                raise DbcError(f"line {number}: SG_ outside a BO_")
            if m.group(4) != "1":
                raise DbcError(f"line {number}: only Intel (little-endian) signals are supported")
            sig = Signal(m.group(1), int(m.group(2)), int(m.group(3)), True, m.group(5) == "-",
                         float(m.group(6)), float(m.group(7)), float(m.group(8)), float(m.group(9)))
            if sig.start_bit + sig.length > 8 * current.length:
                raise DbcError(f"line {number}: {sig.name} runs past the frame")
            current.signals[sig.name] = sig
        elif m := _VALUES.match(line):
            msg = by_id.get(int(m.group(1)))
            if msg is None or m.group(2) not in msg.signals:
                raise DbcError(f"line {number}: VAL_ for an unknown signal")
            pairs = re.findall(r'(\d+)\s+"([^"]*)"', m.group(3))
            msg.signals[m.group(2)].choices = {int(k): v for k, v in pairs}
        elif line.strip() and not line.startswith((" ", "\t")):
            current = None
    return Database(messages)


def load(path: Path) -> Database:
    return parse(Path(path).read_text())


def crc8_sae_j1850(data: bytes) -> int:
    """CRC-8/SAE-J1850: poly 0x1D, init 0xFF, no reflection, xorout 0xFF."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def default_dbc_path() -> Path:
    return Path(__file__).resolve().parents[2] / "io" / "signal_controller.dbc"

