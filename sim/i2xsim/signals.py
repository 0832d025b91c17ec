"""What the controller knows from its fixed-time program: per signal group the
state at any time, the remaining time of the current colour and the next ones
(the V2X-Seq light CSV), and the J2735 event state with its end times (the CAN
frames of io/signal_controller.dbc)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Tuple

from .intersections import GroupKey, Intersection, group_id
from .network import Phase, phases
from .scene import LIGHT_GREEN, LIGHT_RED, LIGHT_YELLOW

COLOR_OF_CHAR = {"G": LIGHT_GREEN, "g": LIGHT_GREEN, "y": LIGHT_YELLOW, "r": LIGHT_RED}

# J2735 MovementPhaseState (DBC event_state).
EVENT_RED = 3
EVENT_PERMISSIVE_GREEN = 5
EVENT_PROTECTED_GREEN = 6
EVENT_PERMISSIVE_CLEARANCE = 7
EVENT_PROTECTED_CLEARANCE = 8
COLOR_OF_EVENT = {EVENT_RED: LIGHT_RED, EVENT_PERMISSIVE_GREEN: LIGHT_GREEN,
                  EVENT_PROTECTED_GREEN: LIGHT_GREEN, EVENT_PERMISSIVE_CLEARANCE: LIGHT_YELLOW,
                  EVENT_PROTECTED_CLEARANCE: LIGHT_YELLOW, 4: LIGHT_RED, 2: LIGHT_RED,
                  9: LIGHT_YELLOW}

# Integer tenths of a second keep every phase boundary exact.
Tenths = int


@dataclass
class Run:
    start: Tenths  # within the cycle
    length: Tenths
    value: int


def _runs(values: List[Tuple[Tenths, int]], cycle: Tenths) -> List[Run]:
    """Merges consecutive (length, value) pieces of one cycle into runs; a run
    that wraps round the cycle end is joined with the first one."""
    runs: List[Run] = []
    t = 0
    for length, value in values:
        if runs and runs[-1].value == value:
            runs[-1].length += length
        else:
            runs.append(Run(t, length, value))
        t += length
    assert t == cycle
    if len(runs) > 1 and runs[0].value == runs[-1].value:
        last = runs.pop()
        runs[0] = Run(last.start, last.length + runs[0].length, runs[0].value)
    return runs


class SignalSchedule:
    def __init__(self, inter: Intersection):
        self.inter = inter
        self.phases: List[Phase] = phases(inter)
        self.cycle: Tenths = round(inter.cycle_s * 10)
        self.offset: Tenths = round(inter.offset_s * 10)
        self.groups: List[GroupKey] = sorted({g for p in self.phases for g in p.group_states},
                                             key=group_id)
        self._colour_runs: Dict[GroupKey, List[Run]] = {}
        self._event_runs: Dict[GroupKey, List[Run]] = {}
        for g in self.groups:
            pieces = [(round(p.duration * 10), p.group_states[g]) for p in self.phases]
            self._colour_runs[g] = _runs([(n, COLOR_OF_CHAR[c]) for n, c in pieces], self.cycle)
            events = []
            last_green = "G"
            for n, c in pieces * 2:  # twice, so a clearance at the start knows its green
                if c in "Gg":
                    last_green = c
                events.append((n, _event_of(c, last_green)))
            self._event_runs[g] = _runs(events[len(pieces):], self.cycle)

    def cycle_position(self, t: Tenths) -> Tenths:
        """Time since the start of the current cycle (stage 0's green)."""
        return (t + self.offset) % self.cycle

    def phase_at(self, t: Tenths) -> Phase:
        pos = self.cycle_position(t)
        for p in self.phases:
            n = round(p.duration * 10)
            if pos < n:
                return p
            pos -= n
        raise AssertionError("cycle position past the last phase")

    def _upcoming(self, runs: List[Run], t: Tenths, count: int) -> List[Tuple[int, Tenths]]:
        """(value, tenths) for the current run (time left) and the next ones (length)."""
        pos = self.cycle_position(t)
        for index, run in enumerate(runs):
            into = (pos - run.start) % self.cycle
            if into < run.length:
                break
        else:
            raise AssertionError("no run covers the cycle position")
        result = [(run.value, run.length - into)]
        for k in range(1, count):
            nxt = runs[(index + k) % len(runs)]
            result.append((nxt.value, nxt.length))
        return result

    def colours(self, g: GroupKey, t: Tenths) -> List[Tuple[int, Tenths]]:
        """Current colour with its remaining time, then the next two with their durations."""
        runs = self._colour_runs[g]
        if len(runs) == 1:  # never changes (not used by our plans, but well defined)
            return [(runs[0].value, self.cycle)] * 3
        return self._upcoming(runs, t, 3)

    def event(self, g: GroupKey, t: Tenths) -> Tuple[int, Tenths]:
        """J2735 event state and the time until it ends."""
        runs = self._event_runs[g]
        if len(runs) == 1:
            return runs[0].value, self.cycle
        return self._upcoming(runs, t, 1)[0]


def _event_of(char: str, last_green: str) -> int:
    if char == "G":
        return EVENT_PROTECTED_GREEN
    if char == "g":
        return EVENT_PERMISSIVE_GREEN
    if char == "y":
        return EVENT_PROTECTED_CLEARANCE if last_green == "G" else EVENT_PERMISSIVE_CLEARANCE
    return EVENT_RED
