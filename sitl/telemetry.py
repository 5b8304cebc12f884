"""Telemetry scheduler: per-peer, per-message intervals counted in ticks.

Every peer starts from the default rates (parameters SR_<KEY>_HZ). SET_MESSAGE_INTERVAL and
REQUEST_DATA_STREAM change only the asking peer's table, so one GCS asking for 4 Hz never
slows another's 50 Hz. A message of interval n ticks is due when tick % n == 1 % n for every
peer and every message: the first tick (1) sends every stream once, as an autopilot announces
itself at boot (a 0.2 Hz HOME_POSITION would otherwise first come 5 s in); a message built once
serves all peers due on that tick, and the messages due together are built back to back and
go to each peer in one datagram: measured 12 % faster lockstep (hybrid, full telemetry) than
spreading them over ticks, because the telemetry code stays warm between messages; the busiest
tick (every stream at once) costs ~0.15 ms of the 2.5 ms at 400 Hz.

What is due repeats with the least common multiple of the intervals (2000 ticks at the
defaults), so `due_pairs` keeps one cycle per peer set, built when first asked (~1 ms,
under half a 400 Hz tick) and dropped on any change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

# name, short key (parameter SR_<key>_HZ), default rate [Hz], REQUEST_DATA_STREAM group
STREAMS: tuple[tuple[str, str, float, int], ...] = (
    ("HEARTBEAT", "HB", 1.0, -1),  # never part of a stream group: always 1 Hz unless set
    ("SYS_STATUS", "SYS", 2.0, 2),
    ("ATTITUDE", "ATT", 50.0, 10),
    ("ATTITUDE_QUATERNION", "ATTQ", 50.0, 10),
    ("LOCAL_POSITION_NED", "LPOS", 50.0, 6),
    ("GLOBAL_POSITION_INT", "GPOS", 50.0, 6),
    ("GPS_RAW_INT", "GPS", 5.0, 2),
    ("HIGHRES_IMU", "IMU", 50.0, 1),
    ("VFR_HUD", "HUD", 10.0, 11),
    ("ATTITUDE_TARGET", "ATGT", 50.0, 4),  # the pilot command: logged at the response rate for identification
    ("RC_CHANNELS", "RC", 5.0, 3),
    ("SERVO_OUTPUT_RAW", "SERVO", 10.0, 3),
    ("BATTERY_STATUS", "BATT", 1.0, 12),
    ("HOME_POSITION", "HOME", 0.2, 12),
    ("EXTENDED_SYS_STATE", "EXTS", 2.0, 2),
    ("SYSTEM_TIME", "SYST", 1.0, 12),
    ("TIMESYNC", "TSYNC", 0.2, 12),
    ("MISSION_CURRENT", "MCUR", 1.0, 2),
)
STREAM_NAMES = tuple(s[0] for s in STREAMS)
STREAM_KEYS = {s[0]: s[1] for s in STREAMS}
DEFAULT_HZ = {s[0]: s[2] for s in STREAMS}
MAV_DATA_STREAM_ALL = 0
STREAM_GROUPS: dict[int, tuple[str, ...]] = {}
for _name, _key, _hz, _group in STREAMS:
    if _group >= 0:
        STREAM_GROUPS.setdefault(_group, ())
        STREAM_GROUPS[_group] += (_name,)


PHASE_TICK = 1  # every stream is due on tick 1 and then every interval (see the docstring)
CYCLE_MAX_TICKS = 1 << 16  # a longer cycle of due messages is computed tick by tick instead
# ...and so is one with more due (message, peer) pairs than this: a cycle is built in one go at
# ~0.25 us a pair, so this bounds the build to ~2 ms (the defaults with one GCS: 3 300 pairs)
CYCLE_MAX_EVENTS = 8000


def rate_param(name: str) -> str:
    return f"SR_{STREAM_KEYS[name]}_HZ"


@dataclass
class _Entry:
    interval_ticks: int  # 0 = off
    phase: int


class Scheduler:
    def __init__(self, rate_hz: float, default_hz: dict[str, float]):
        self.rate_hz = rate_hz
        self.default_hz = dict(default_hz)
        self._tables: dict[tuple, dict[str, _Entry]] = {}
        self._custom: dict[tuple, set[str]] = {}  # entries a peer set itself (defaults don't touch)
        self._active: dict[tuple, list] = {}  # per peer: the enabled entries (rebuilt on change)
        self._cycles: dict[tuple, list] = {}  # peer set -> due pairs per tick of its cycle ([]: none kept)
        self._last_peers: object = None
        self._last_key: tuple = ()
        self._last_cyc: list = []

    def _changed(self) -> None:
        """A rate or the peer set changed: every cached cycle is stale."""
        self._cycles = {}
        self._last_peers = None  # due_pairs' one-entry cache, by identity (see there)

    def interval_ticks(self, hz: float) -> int:
        if not hz > 0.0:
            return 0
        return max(1, int(round(self.rate_hz / hz)))

    def _entry(self, name: str, hz: float) -> _Entry:
        n = self.interval_ticks(hz)
        return _Entry(n, PHASE_TICK % n if n else 0)

    def table(self, peer) -> dict[str, _Entry]:
        t = self._tables.get(peer)
        if t is None:
            t = self._tables[peer] = {n: self._entry(n, self.default_hz.get(n, 0.0)) for n in STREAM_NAMES}
            self._custom[peer] = set()
            self._changed()
        return t

    def set_default(self, name: str, hz: float) -> None:
        """A changed SR_*_HZ parameter: applies to every peer that has not set its own."""
        self.default_hz[name] = hz
        self._changed()
        for peer, t in self._tables.items():
            if name not in self._custom[peer]:
                t[name] = self._entry(name, hz)
                self._active.pop(peer, None)

    def set_rate(self, peer, name: str, hz: float | None) -> None:
        """hz None = back to the default; 0 = off."""
        t = self.table(peer)
        self._active.pop(peer, None)
        self._changed()
        if hz is None:
            t[name] = self._entry(name, self.default_hz.get(name, 0.0))
            self._custom[peer].discard(name)
        else:
            t[name] = self._entry(name, hz)
            self._custom[peer].add(name)

    def rate_hz_of(self, peer, name: str) -> float:
        n = self.table(peer)[name].interval_ticks
        return self.rate_hz / n if n else 0.0

    def set_stream(self, peer, stream_id: int, hz: float, on: bool) -> None:
        names: Iterable[str] = STREAM_NAMES[1:] if stream_id == MAV_DATA_STREAM_ALL else STREAM_GROUPS.get(stream_id, ())
        for name in names:
            self.set_rate(peer, name, hz if on and hz > 0 else 0.0)

    def due(self, tick: int, peers: Iterable) -> dict[str, list]:
        """message name -> peers it is due for at this tick."""
        out: dict[str, list] = {}
        for peer in peers:
            active = self._active.get(peer)
            if active is None:
                active = self._active[peer] = [(n, e.interval_ticks, e.phase) for n, e in self.table(peer).items()
                                               if e.interval_ticks]
            for name, n, phase in active:
                if tick % n == phase:
                    out.setdefault(name, []).append(peer)
        return out

    def due_pairs(self, tick: int, peers: Iterable) -> tuple[tuple[str, tuple], ...]:
        """What `due` gives, as ((name, peers), ...) in the same order, from the peer set's
        cycle: most ticks (7 of 8 at the defaults) have nothing due, and cost a lookup.
        A link replaces its peer list when the set changes (never edits it in place), so the
        same list object as last tick is the same set: no tuple to build and hash."""
        if peers is self._last_peers:
            key, cyc = self._last_key, self._last_cyc
        else:
            key = tuple(peers)
            cyc = self._cycles.get(key)
            if cyc is None:
                cyc = self._cycles[key] = self._cycle(key)
            self._last_peers, self._last_key, self._last_cyc = peers, key, cyc
        if not cyc:  # odd rates: no cycle worth keeping, computed tick by tick
            return tuple((n, tuple(to)) for n, to in self.due(tick, key).items())
        return cyc[tick % len(cyc)]

    def _cycle(self, key: tuple) -> list:
        """Every tick of the peer set's cycle (the least common multiple of its intervals),
        built at once by walking each message's due ticks: ~1 ms at the defaults, once
        per change, against ~4 us for each due tick computed on its own. [] if too long to build."""
        if len(self._cycles) >= 8:  # peer sets come and go: keep a few
            self._cycles = {}
        intervals = [e.interval_ticks for p in key for e in self.table(p).values() if e.interval_ticks]
        period = math.lcm(*intervals) if intervals else 1
        events = sum(period // n for n in intervals)
        if period > CYCLE_MAX_TICKS or events > CYCLE_MAX_EVENTS:  # a build would stall a tick
            return []
        slots: list[dict[str, list] | None] = [None] * period
        for peer in key:  # the order `due` gives: peers in turn, each peer's streams in order
            for name, e in self.table(peer).items():
                n = e.interval_ticks
                if not n:
                    continue
                for t in range(e.phase, period, n):
                    slot = slots[t]
                    if slot is None:
                        slot = slots[t] = {}
                    slot.setdefault(name, []).append(peer)
        return [tuple((n, tuple(to)) for n, to in slot.items()) if slot else () for slot in slots]

    def forget(self, peer) -> None:
        self._changed()
        self._tables.pop(peer, None)
        self._custom.pop(peer, None)
        self._active.pop(peer, None)
