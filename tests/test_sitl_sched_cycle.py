"""The scheduler's cached cycle (`due_pairs`) gives exactly what `due` computes, tick by tick,
in the same order, through rate changes, new peers and rates whose cycle is too long to keep."""

from __future__ import annotations

from sitl import telemetry
from sitl.telemetry import Scheduler

A, B, LOG = ("127.0.0.1", 1), ("127.0.0.1", 2), ("tlog", 0)


def _same(s: Scheduler, peers, ticks) -> int:
    peers = list(peers)  # one list throughout, as a link keeps its peer list until the set changes
    n = 0
    for tick in ticks:
        want = tuple((name, tuple(to)) for name, to in s.due(tick, peers).items())
        got = s.due_pairs(tick, peers)
        assert got == want, (tick, got, want)
        n += len(got)
    return n


def test_cycle_matches_due_through_changes():
    s = Scheduler(400.0, telemetry.DEFAULT_HZ)
    assert _same(s, [A, LOG], range(0, 4500)) > 0  # more than one 2000-tick cycle
    s.set_rate(B, "ATTITUDE", 400.0)  # a new peer with its own rate
    s.set_rate(A, "HIGHRES_IMU", 0.0)
    assert _same(s, [A, B, LOG], range(4500, 9000)) > 0
    s.set_default("GPS_RAW_INT", 3.0)
    s.set_stream(B, telemetry.MAV_DATA_STREAM_ALL, 4.0, True)
    assert _same(s, [B, A], range(9000, 13000)) > 0
    s.forget(B)
    assert _same(s, [A], range(13000, 15000)) > 0


def test_rates_with_a_long_cycle_fall_back_to_computing_each_tick():
    s = Scheduler(400.0, telemetry.DEFAULT_HZ)
    for name, hz in (("ATTITUDE", 400.0 / 251), ("VFR_HUD", 400.0 / 257), ("SYS_STATUS", 400.0 / 263)):
        s.set_rate(A, name, hz)
    assert _same(s, [A], range(0, 3000)) > 0
    assert not any(s._cycles.values())  # 251 * 257 * 263 * ... ticks: nothing kept


def test_a_rate_raised_between_due_ticks_is_due_from_the_next_tick():
    s = Scheduler(400.0, telemetry.DEFAULT_HZ)
    assert _same(s, [A], range(0, 3)) > 0  # tick 1 sent everything; the next is 9 (50 Hz)
    s.set_rate(A, "ATTITUDE", 400.0)  # every tick from now
    assert all(("ATTITUDE", (A,)) in s.due_pairs(t, [A]) for t in range(3, 9))
    assert _same(s, [A], range(9, 500)) > 0


def test_a_cycle_too_busy_to_build_in_one_tick_is_computed_tick_by_tick():
    s = Scheduler(400.0, telemetry.DEFAULT_HZ)
    s.set_rate(A, "ATTITUDE", 400.0)  # every tick, over ...
    s.set_rate(A, "VFR_HUD", 400.0 / 64)  # ... an 8000-tick cycle: > CYCLE_MAX_EVENTS pairs
    assert _same(s, [A], range(0, 600)) > 600
    assert not any(s._cycles.values())
