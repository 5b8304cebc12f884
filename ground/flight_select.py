"""Flight files -> uniform segments, for every command that reads flights (fit, validate,
inspect, discrepancy): `load_flights(paths, opts)` reads, selects and resamples.

1. Read (`read_flight`): NPZ natively, every other format through ground.readers.read_log
   with the options' column map / stick map.
2. Rebase (`rebase`): times relative to the log's start (meta `t_offset_s` keeps the
   offset), so an epoch clock gives the same clean grid as a boot clock.
3. Select: modes (a name the log lacks is an error listing the log's modes), airborne time
   (ground.airborne: the landed state, else from the data), a window, a half.
4. Accelerometer (ground.accel): a constant bias seen at rest removed, and raw specific
   force faster than the grid averaged down to it before resampling.
5. Resample (ground.align): gaps split segments, so no value is made up across a gap.

What was done is recorded in each segment's meta for ground.quality's verdicts.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ground.flightlog import FlightLog, MissingSignals, ModeSegment, Series
from ground.input_options import DEFAULT_RATE_HZ, InputOptions
from ground.names import ACCEL_NED, COMMANDS, EULER, INPUT, OUTPUT, POSITION_NED, SPECIFIC_FORCE, VELOCITY_NED
from ground.uniform import SAMPLE_TIME_RTOL, Uniform, uniform_step

# what identification reads, when present
WANTED = (*INPUT.values(), *OUTPUT.values(), *EULER, "p_rad_s", "q_rad_s", "r_rad_s", *SPECIFIC_FORCE,
          *VELOCITY_NED, *ACCEL_NED, *POSITION_NED)

# the old name of the options (tests and tools use Selection(rate_hz=..., modes=..., ...))
Selection = InputOptions


class FlightError(ValueError):
    """A flight file cannot be used; the message names the file and the reason."""


def read_flight(path: str | Path, opts: InputOptions = InputOptions()) -> FlightLog:
    p = Path(path)
    if not p.exists():
        raise FlightError(f"{p}: no such file")
    if p.suffix.lower() == ".npz":
        try:
            log = FlightLog.load_npz(p)
        except (ValueError, OSError, KeyError) as e:
            raise FlightError(f"{p}: not a readable mavquad NPZ flight ({e})") from None
        log.meta.setdefault("source", str(p))
        return log
    try:
        from ground.readers import detect_format, read_log
    except ImportError:
        raise FlightError(f"{p}: only NPZ flights can be read in this installation") from None
    try:
        options = {}
        if opts.stick_map:
            if detect_format(p) not in ("tlog", "dataflash"):
                raise FlightError(f"{p}: --stick-map applies to tlog and DataFlash logs only")
            from ground.readers.sticks import load_stick_map

            options["stick_map"] = load_stick_map(opts.stick_map)
        log = read_log(p, opts.column_map, **options)
    except (ValueError, OSError) as e:
        if isinstance(e, FlightError):
            raise
        msg = str(e)
        raise FlightError(msg if msg.startswith(str(p)) else f"{p}: {msg}") from None
    log.meta.setdefault("source", str(p))
    return log


def rebase(log: FlightLog) -> FlightLog:
    """The same log with times relative to its start; meta t_offset_s += the start.

    Why: a grid t = k / rate on an epoch clock (t ≈ 1.7e9 s) has steps that differ by float
    resolution (0.00999999 s), which breaks every "same sample time" comparison after it.
    """
    if not log.series:
        return log
    t0 = log.t_range_s[0]
    if t0 == 0.0:
        log.meta.setdefault("t_offset_s", 0.0)
        return log
    series = {n: Series(s.t_s - t0, s.v) for n, s in log.series.items()}
    segs = [ModeSegment(g.t_start_s - t0, g.t_end_s - t0, g.mode, g.armed) for g in log.segments]
    meta = dict(log.meta)
    meta["t_offset_s"] = float(meta.get("t_offset_s", 0.0)) + t0
    if meta.get("airborne_intervals_s") is not None:
        meta["airborne_intervals_s"] = [[a - t0, b - t0] for a, b in meta["airborne_intervals_s"]]
    return FlightLog(series, segs, meta)


# In native_rates: a time between value changes over this many times the median one is a
# hold, not an update interval.
HOLD_FACTOR = 5.0


def native_rates(log: FlightLog, names: Sequence[str]) -> dict[str, float | None]:
    """Update rate [Hz] of each signal as logged (None: fewer than 2 samples).

    What the reader measured from the signal's own time stamps comes first (meta
    signal_sources, ground.readers.provenance). Otherwise the rate of new values, not of rows:
    a merged table repeats a slow signal on every row (the S250AQ CSV holds its 47 Hz
    references on 94 Hz rows), so a measured signal's rate is the row rate or the rate of
    value changes (holds left out), whichever is lower. A command is held by nature (a step
    holds for seconds), so its value changes say nothing of its sampling: its row rate.
    """
    sources = log.meta.get("signal_sources") or {}
    out: dict[str, float | None] = {}
    for n in names:
        logged = (sources.get(n) or {}).get("native_rate_hz")
        if logged:
            out[n] = float(logged)
            continue
        t, v = log.series[n].t_s, log.series[n].v
        if t.size < 2 or not t[-1] > t[0]:
            out[n] = None
            continue
        rate = float((t.size - 1) / (t[-1] - t[0]))
        d = np.diff(t[1:][np.diff(v) != 0])
        if n not in COMMANDS and d.size > 1:
            # a pause much longer than the typical update is the signal holding still
            # (at rest), not its rate
            d = d[d <= HOLD_FACTOR * float(np.median(d))]
            rate = min(rate, float(d.size / d.sum()))
        out[n] = rate
    return out


def modes_in_log(log: FlightLog) -> list[str]:
    return list(dict.fromkeys(g.mode for g in log.segments))


def check_modes(log: FlightLog, modes: Sequence[str] | None) -> None:
    """FlightError naming the log's modes when a requested mode is not among them."""
    if modes is None:
        return
    have = modes_in_log(log)
    missing = [m for m in modes if m.upper() not in {h.upper() for h in have}]
    if missing:
        src = log.meta.get("source", "log")
        listed = ", ".join(have) if have else "none (the log has no mode information)"
        raise FlightError(f"{src}: mode {', '.join(missing)} is not in the log; its modes: {listed}")


def segments(log: FlightLog, opts: InputOptions) -> list[Uniform]:
    """Uniform segments of the selected time of one (rebased) log."""
    from ground import accel
    from ground.airborne import detect

    names = [n for n in WANTED if n in log.series]
    src = log.meta.get("source", "log")
    if not names:
        raise FlightError(f"{src}: none of the signals identification uses")
    check_modes(log, opts.modes)
    info = {"native_rate_hz": native_rates(log, names), "time_base": log.meta.get("time_base"),
            "t_offset_s": float(log.meta.get("t_offset_s", 0.0)), "modes_in_log": modes_in_log(log),
            "selection": opts.describe(), "airborne_selected": opts.airborne}
    try:
        air = detect(log, opts.hover_thrust_norm)
    except MissingSignals as e:
        if opts.airborne:
            raise FlightError(str(e)) from None
        air = None
    info["airborne"] = air.to_json() if air is not None else None
    step = _same_grid_step(log, names)
    rate = opts.rate_hz or (1.0 / step if step is not None else DEFAULT_RATE_HZ)
    log, info["accelerometer"] = accel.prepare(log, rate, air)
    if not opts.selects and step is not None and abs(step * rate - 1.0) <= SAMPLE_TIME_RTOL:
        from ground.uniform import uniform_from_log

        u = uniform_from_log(FlightLog({n: log.series[n] for n in names}, log.segments, log.meta), rate)
        out = [u]  # already uniform (synthetic, aligned NPZ): no resampling
    else:
        out = _aligned(log, names, opts, rate, air)
    for u in out:
        u.meta.update({k: v for k, v in log.meta.items() if k not in u.meta})
        u.meta["rate_hz"] = rate
        u.meta["input"] = info
        if opts.mass_kg is not None:
            u.meta["mass_kg"] = opts.mass_kg
    return out


def _same_grid_step(log: FlightLog, names: Sequence[str]) -> float | None:
    """The step when every used signal shares one uniform time base, else None."""
    t0 = log.series[names[0]].t_s
    if not all(len(log.series[n].t_s) == len(t0) and np.array_equal(log.series[n].t_s, t0) for n in names):
        return None
    return uniform_step(t0)


def _aligned(log: FlightLog, names: Sequence[str], opts: InputOptions, rate: float, air) -> list[Uniform]:
    from ground import align as al

    src = log.meta.get("source", "log")
    segs = al.align(log, rate, names, max_gap_s=opts.max_gap_s, modes=opts.modes,
                    airborne=True if opts.airborne else None, min_duration_s=0.0, air=air)
    out = list(segs)
    if opts.window_s is not None:
        a, b = opts.window_s
        out = [u.window(a, b) for u in out]
    if opts.half is not None:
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
        out = [u.window(-math.inf, cut_t) if opts.half == "first" else u.window(cut_t, math.inf) for u in out]
    out = [u for u in out if len(u) > 2 and u.t_s[-1] - u.t_s[0] >= opts.min_duration_s]
    if not out:
        raise FlightError(f"{src}: the selection ({opts.describe()}) leaves no segment of at least "
                          f"{opts.min_duration_s:g} s with every signal")
    return out


def load_flights(paths: Sequence[str | Path], opts: InputOptions = InputOptions()) -> list[Uniform]:
    """Read, select and resample every flight file; one list of uniform segments."""
    out = []
    for p in paths:
        log = rebase(read_flight(p, opts))
        try:
            out.extend(segments(log, opts))
        except MissingSignals as e:
            raise FlightError(str(e)) from None
    return out


load = load_flights  # the old name
