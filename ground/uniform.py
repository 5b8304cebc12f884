"""A flight on one uniform time grid (`Uniform`), the type identification, validation and
alignment share; `uniform_from_log` puts a FlightLog (or a synthetic FlightRecord) on one.

Grid times are exact multiples of the sample time from the grid's origin, so two grids at
the same rate share instants and `dt_s` is the same number everywhere. Times of a log read
by `ground.flight_select` are relative to the log's start (meta `t_offset_s` holds what was
subtracted), so an epoch-stamped log (t ≈ 1.7e9 s, where a float's resolution is 0.24 µs)
still gets a clean 0.01 s step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from ground.derived import derive_columns
from ground.flightlog import FlightLog, MissingSignals
from ground.names import COMMANDS, WRAPPING_ANGLES
from models import frames
from models.experiment import FlightRecord

# Two sample times (or time stamps) closer than this are the same [s]: log clocks tick in
# µs at best, and an epoch stamp in a float is resolved to 0.24 µs.
TIME_TOLERANCE_S = 1e-6
# A grid instant and a sample closer than this are the same instant [s]: grid times k / rate
# land a few ulp off the exact value (1e-16 relative), far below any clock's tick.
GRID_EPS_S = 1e-9


@dataclass
class Uniform:
    """Signals on one uniform time grid (a flight, or one contiguous piece of one).

    meta keys the loaders set: source, rate_hz, t_offset_s (added to t_s gives the log's own
    time), mode (the mode segment it lies in, when selected by mode), and what
    ground.quality reads (native rates, time base, airborne source, accelerometer).
    """

    t_s: np.ndarray
    cols: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def dt_s(self) -> float:
        if len(self.t_s) < 2:
            return 0.0
        step = float(self.t_s[1] - self.t_s[0])
        rate = self.meta.get("rate_hz")
        if rate and abs(step * rate - 1.0) <= SAMPLE_TIME_RTOL:  # the grid's own step, not a difference of two of its times
            return 1.0 / float(rate)
        return step

    @property
    def columns(self) -> dict[str, np.ndarray]:  # the align.AlignedSegment spelling
        return self.cols

    @property
    def mode(self) -> str | None:
        return self.meta.get("mode")

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if self.t_s.size > 1 else 0.0

    def __len__(self) -> int:
        return len(self.t_s)

    def has(self, name: str) -> bool:
        return name in self.cols

    def matrix(self, names: Sequence[str]) -> np.ndarray:
        """(n, len(names)) array of the named columns."""
        return np.stack([self.cols[n] for n in names], axis=-1)

    def take(self, mask: np.ndarray) -> "Uniform":
        return Uniform(self.t_s[mask], {k: v[mask] for k, v in self.cols.items()}, dict(self.meta))

    def window(self, t0_s: float, t1_s: float) -> "Uniform":
        return self.take((self.t_s >= t0_s) & (self.t_s < t1_s))

    def split(self, fraction: float) -> tuple["Uniform", "Uniform"]:
        """First `fraction` of the samples and the rest (identify / validate in time)."""
        k = int(round(len(self) * fraction))
        idx = np.arange(len(self))
        return self.take(idx < k), self.take(idx >= k)


# Two sample times are the same when they differ by less than this fraction (a µs a second:
# the clock resolution accumulated over one second of samples).
SAMPLE_TIME_RTOL = 1e-6


def same_sample_time(dts: Iterable[float]) -> bool:
    """True when the sample times are one (to SAMPLE_TIME_RTOL)."""
    d = list(dts)
    return not d or max(d) - min(d) <= SAMPLE_TIME_RTOL * max(d)


def uniform_step(t: np.ndarray) -> float | None:
    """The step of t when its samples sit on a uniform grid to within TIME_TOLERANCE_S,
    else None."""
    t = np.asarray(t, float)
    if len(t) < 3:
        return None
    dt = (t[-1] - t[0]) / (len(t) - 1)
    if not dt > 0:
        return None
    k = np.arange(len(t))
    return float(dt) if float(np.max(np.abs(t - (t[0] + k * dt)))) <= TIME_TOLERANCE_S else None


def uniform_from_log(log: FlightLog | FlightRecord, rate_hz: float | None = None) -> Uniform:
    """Put a FlightLog (or a synthetic flight's models.experiment.FlightRecord) on one
    uniform grid.

    A log already on one uniform time base (synthetic flights, aligned NPZ) is taken as is
    (its times snapped to the exact grid). Otherwise it is resampled at rate_hz: commands
    held from their previous sample (what the autopilot saw), responses linearly
    interpolated.
    """
    if isinstance(log, FlightRecord):
        log = FlightLog.from_columns(*log)
    if not log.series:
        raise MissingSignals(f"{log.meta.get('source', 'log')}: no signals")
    ts = [s.t_s for s in log.series.values()]
    first = ts[0]
    same = all(len(t) == len(first) and np.array_equal(t, first) for t in ts)
    step = uniform_step(first) if same else None
    if step is not None and (rate_hz is None or abs(step * rate_hz - 1.0) <= SAMPLE_TIME_RTOL):
        meta = dict(log.meta)
        # the asked rate (the step matched it to SAMPLE_TIME_RTOL), else the log's own
        own = meta.get("rate_hz")
        if rate_hz is not None:
            meta["rate_hz"] = float(rate_hz)
        elif not (own and abs(float(own) * step - 1.0) <= SAMPLE_TIME_RTOL):
            meta["rate_hz"] = 1.0 / step
        t = first[0] + np.arange(len(first)) / float(meta["rate_hz"])
        if np.max(np.abs(t - first)) <= GRID_EPS_S:
            t = first.copy()  # already on the grid to float precision: keep the times as given
        return Uniform(t, {k: s.v.copy() for k, s in log.series.items()}, meta)
    rate = rate_hz or 100.0
    t0 = max(float(s.t_s[0]) for s in log.series.values() if len(s.t_s))
    t1 = min(float(s.t_s[-1]) for s in log.series.values() if len(s.t_s))
    if not t1 > t0:
        raise MissingSignals(f"{log.meta.get('source', 'log')}: signals do not overlap in time")
    t = t0 + np.arange(int(math.floor((t1 - t0) * rate + GRID_EPS_S * rate)) + 1) / rate
    cols = {}
    for name, s in log.series.items():
        if name in COMMANDS:
            i = np.clip(np.searchsorted(s.t_s, t + GRID_EPS_S, side="right") - 1, 0, len(s.t_s) - 1)
            cols[name] = s.v[i]
        elif name in WRAPPING_ANGLES:
            cols[name] = frames.wrap_pi_array(np.interp(t, s.t_s, np.unwrap(s.v)))
        else:
            cols[name] = np.interp(t, s.t_s, s.v)
    meta = dict(log.meta)
    meta["rate_hz"] = rate
    return Uniform(t, cols, meta)


def derive_signals(u: Uniform, mass_kg: float | None = None) -> Uniform:
    """Fill derivable subsystem outputs (ground.derived): Euler yaw rate from body rates (or
    from yaw), world accelerations from accelerometer + attitude, and thrust [N] from the
    accelerometer (T ≈ -m f_z; mass: mass_kg, else meta mass_kg, else 1 kg, a scale choice)."""
    m = mass_kg if mass_kg is not None else float(u.meta.get("mass_kg", 1.0))
    return Uniform(u.t_s, derive_columns(u.t_s, u.cols, m), u.meta)
