"""Flight files -> uniform segments for fit and validate (shared by both CLIs).

NPZ (FlightLog.save_npz) is read natively; every other format goes through
ground.readers.read_log when that module is installed. Selection (mode, airborne, a time
window, a half of the selected time) happens before resampling, and gaps split segments
(ground.align), so no value is made up across a gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from ground.flightlog import FlightLog, MissingSignals
from ground.identify import INPUT, OUTPUT, Uniform, uniform_from_log

# what identification reads, when present
WANTED = (*INPUT.values(), *OUTPUT.values(), "yaw_rad", "p_rad_s", "q_rad_s", "r_rad_s", "fz_frd_m_s2",
          "vx_ned_m_s", "vy_ned_m_s", "vz_ned_m_s", "ax_ned_m_s2", "ay_ned_m_s2", "az_ned_m_s2")


class FlightError(ValueError):
    """A flight file cannot be used; the message names the file and the reason."""


@dataclass(frozen=True)
class Selection:
    rate_hz: float | None = None  # None: keep a log that is already uniform as it is
    modes: tuple[str, ...] | None = None  # e.g. ("MANUAL",)
    airborne: bool = False  # keep only airborne time
    window_s: tuple[float, float] | None = None  # absolute log time
    half: str | None = None  # "first" / "second" half of the selected time
    max_gap_s: float = 0.5
    min_duration_s: float = 2.0


def read_flight(path: str | Path) -> FlightLog:
    p = Path(path)
    if not p.exists():
        raise FlightError(f"{p}: no such file")
    if p.suffix.lower() == ".npz":
        try:
            return FlightLog.load_npz(p)
        except (ValueError, OSError, KeyError) as e:
            raise FlightError(f"{p}: not a readable mavquad NPZ flight ({e})") from None
    try:
        from ground.readers import read_log
    except ImportError:
        raise FlightError(f"{p}: only NPZ flights can be read in this installation") from None
    try:
        return read_log(p)
    except (ValueError, OSError) as e:
        raise FlightError(f"{p}: {e}") from None


def segments(log: FlightLog, sel: Selection) -> list[Uniform]:
    """Uniform segments of the selected time."""
    names = [n for n in WANTED if n in log.series]
    if not names:
        raise FlightError(f"{log.meta.get('source', 'log')}: none of the signals identification uses")
    plain = sel.modes is None and not sel.airborne and sel.window_s is None and sel.half is None
    if plain and _all_same_grid(log, names):
        u = uniform_from_log(FlightLog({n: log.series[n] for n in names}, log.segments, log.meta))
        if sel.rate_hz is None or abs(1.0 / u.dt_s - sel.rate_hz) < 1e-6 * sel.rate_hz:
            return [u]  # already uniform (synthetic, aligned NPZ): no resampling
    return _aligned(log, names, sel)


def _all_same_grid(log: FlightLog, names: Sequence[str]) -> bool:
    t0 = log.series[names[0]].t_s
    if len(t0) < 3 or not all(len(log.series[n].t_s) == len(t0) and (log.series[n].t_s == t0).all() for n in names):
        return False
    d = t0[1:] - t0[:-1]
    return bool(abs(d.max() - d.min()) <= 1e-6 * d.mean())


def _aligned(log: FlightLog, names: Sequence[str], sel: Selection) -> list[Uniform]:
    from ground import align as al

    src = log.meta.get("source", "log")
    rate = sel.rate_hz or 100.0
    segs = al.align(log, rate, names, max_gap_s=sel.max_gap_s, modes=sel.modes,
                    airborne=True if sel.airborne else None, min_duration_s=0.0)
    out = [Uniform(s.t_s, dict(s.columns), dict(log.meta)) for s in segs]
    if sel.window_s is not None:
        a, b = sel.window_s
        out = [u.window(a, b) for u in out]
    if sel.half is not None:
        total = sum(len(u) for u in out)
        if total == 0:
            raise FlightError(f"{src}: nothing selected")
        # the time at which half the selected samples lie before
        cut_k = total // 2
        seen, cut_t = 0, math.inf
        for u in out:
            if seen + len(u) > cut_k:
                cut_t = float(u.t_s[cut_k - seen])
                break
            seen += len(u)
        out = [u.window(-math.inf, cut_t) if sel.half == "first" else u.window(cut_t, math.inf) for u in out]
    out = [u for u in out if len(u) > 2 and u.t_s[-1] - u.t_s[0] >= sel.min_duration_s]
    if not out:
        raise FlightError(f"{src}: the selection leaves no segment of at least {sel.min_duration_s:g} s")
    for u in out:
        u.meta["rate_hz"] = rate
    return out


def load(paths: Sequence[str | Path], sel: Selection) -> list[Uniform]:
    out = []
    for p in paths:
        log = read_flight(p)
        log.meta.setdefault("source", str(p))
        try:
            out.extend(segments(log, sel))
        except MissingSignals as e:
            raise FlightError(str(e)) from None
    return out
