"""Signal plans: realistic phases and a schedule consistent with itself."""
import pytest

from i2xsim.intersections import ALL_RED_S, GEOMETRIES, YELLOW_S, group_id, make_intersection
from i2xsim.network import phases
from i2xsim.scene import LIGHT_GREEN, LIGHT_RED, LIGHT_YELLOW
from i2xsim.signals import EVENT_PERMISSIVE_GREEN, EVENT_PROTECTED_GREEN, SignalSchedule


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_cycles_lie_in_60_to_150_s_and_vary_between_sites(geometry):
    cycles = [make_intersection(geometry, v, seed=1).cycle_s for v in range(6)]
    assert all(60 <= c <= 150 for c in cycles)
    assert len(set(cycles)) > 1


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_every_green_ends_in_3s_yellow_then_all_red(geometry):
    inter = make_intersection(geometry, 0, seed=1)
    ph = phases(inter)
    assert sum(p.duration for p in ph) == pytest.approx(inter.cycle_s)
    n = len(ph)
    for i, p in enumerate(ph):
        for g, s in p.group_states.items():
            nxt = ph[(i + 1) % n].group_states[g]
            if s in "Gg" and nxt not in "Gg":
                assert nxt == "y" and ph[(i + 1) % n].duration == YELLOW_S
                assert ph[(i + 2) % n].group_states[g] == "r"
                assert ph[(i + 2) % n].duration == ALL_RED_S
                # Clearance: no group turns green during the yellow or the all-red.
                for k in (1, 2):
                    for h, x in ph[(i + k) % n].group_states.items():
                        assert x in "ry" or p.group_states[h] == x
            if s == "y":
                assert nxt == "r"


def test_medium_left_turns_are_protected_then_permissive():
    inter = make_intersection("medium", 0, seed=1)
    sched = SignalSchedule(inter)
    left = (0, "L")
    events = {sched.event(left, t)[0] for t in range(sched.cycle)}
    assert {EVENT_PROTECTED_GREEN, EVENT_PERMISSIVE_GREEN} <= events


def test_schedule_colours_cover_the_cycle_and_count_down():
    inter = make_intersection("t_junction", 1, seed=3)
    sched = SignalSchedule(inter)
    for g in sched.groups:
        seen = set()
        for t in range(sched.cycle):
            (c1, r1), (c2, r2), (c3, _) = sched.colours(g, t)
            seen.add(c1)
            assert r1 >= 1 and r2 >= 1 and c1 != c2 and c2 != c3
            nxt = sched.colours(g, t + 1)
            if r1 > 1:
                assert nxt[0] == (c1, r1 - 1)
            else:
                assert nxt[0] == (c2, r2)
        assert seen == {LIGHT_GREEN, LIGHT_YELLOW, LIGHT_RED}
        assert 1 <= group_id(g) <= 32


def test_held_out_sites_cover_the_last_variant_and_whole_geometries():
    from i2xsim.build_dataset import held_out_intersections
    assert held_out_intersections("default", 3) == [f"{g}_2" for g in GEOMETRIES]
    held = held_out_intersections("default", 3, ["skewed"])
    assert set(held) == {f"{g}_2" for g in GEOMETRIES} | {"skewed_0", "skewed_1"}
