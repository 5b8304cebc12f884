"""Alignment: a FlightLog's per-signal series -> fixed-rate segments for identification.

- Commands (the *_ref_* signals by default) are held from their previous sample (causal
  zero-order hold: the value a controller would have been acting on at that instant).
- Responses are linearly interpolated; wrapping angles (roll, yaw) are unwrapped first and
  wrapped back after, so a yaw crossing ±π does not sweep through zero.
- No value is ever made up across a gap: wherever any chosen signal has two consecutive
  samples more than `max_gap_s` apart, the output splits into separate segments.
- `select` restricts to mode segments (e.g. MANUAL) and to airborne (or on-ground) time.

The output grid is t = k / rate_hz for integer k, so alignments of different logs or
signals at the same rate share sample instants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from ground.flightlog import FlightLog, MissingSignals
from ground.readers.common import COMMANDS, WRAPPING_ANGLES
from models import frames

Interval = tuple[float, float]


@dataclass(frozen=True)
class AlignedSegment:
    t_s: np.ndarray  # uniform times [s], shape (n,)
    columns: dict[str, np.ndarray]  # signal -> values at t_s, shape (n,)
    mode: str | None = None  # the mode segment it lies in, when selection was by mode

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if self.t_s.size > 1 else 0.0

    def matrix(self, names: Sequence[str]) -> np.ndarray:
        """(n, len(names)) array of the named columns."""
        return np.stack([self.columns[n] for n in names], axis=-1)


# ---------------------------------------------------------------- interval algebra


def _intersect(a: list[Interval], b: list[Interval]) -> list[Interval]:
    out, i, j = [], 0, 0
    a, b = sorted(a), sorted(b)
    while i < len(a) and j < len(b):
        lo, hi = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if hi > lo:
            out.append((lo, hi))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


def _merge(iv: Iterable[Interval]) -> list[Interval]:
    out: list[Interval] = []
    for lo, hi in sorted(iv):
        if out and lo <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], hi))
        else:
            out.append((lo, hi))
    return out


def coverage(t_s: np.ndarray, max_gap_s: float) -> list[Interval]:
    """Intervals spanned by samples no more than max_gap_s apart."""
    t = np.asarray(t_s, float)
    if t.size < 2:
        return []
    breaks = np.flatnonzero(np.diff(t) > max_gap_s)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [t.size - 1]])
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends) if t[b] > t[a]]


def airborne_intervals(log: FlightLog, thrust_above: float | None = None) -> list[Interval]:
    """Airborne time: what the reader found (meta 'airborne_intervals_s'), else thrust command
    above `thrust_above` while armed. MissingSignals when neither is available."""
    if thrust_above is None and "airborne_intervals_s" in log.meta:
        return [(float(a), float(b)) for a, b in log.meta["airborne_intervals_s"]]
    if "thrust_ref_norm" not in log.series:
        raise MissingSignals(f"{log.meta.get('source', 'log')}: selecting airborne time needs an airborne "
                             "state from the reader or thrust_ref_norm; the log has neither")
    from ground.readers.common import intervals_from_mask

    s = log.series["thrust_ref_norm"]
    out = intervals_from_mask(s.t_s, s.v > (0.15 if thrust_above is None else thrust_above))
    armed = [(g.t_start_s, g.t_end_s) for g in log.segments if g.armed]
    return _intersect(out, armed) if log.segments else out


def select(log: FlightLog, modes: Iterable[str] | None = None, airborne: bool | None = None,
           armed: bool | None = None) -> list[tuple[Interval, str | None]]:
    """Time intervals to keep, each with its mode name (None when not selecting by mode).

    modes: keep only mode segments with these names (case-insensitive); airborne: True keeps
    airborne time, False on-ground time; armed: likewise for the armed state.
    """
    lo, hi = log.t_range_s
    base: list[tuple[Interval, str | None]] = [((lo, hi), None)]
    if modes is not None or armed is not None:
        if not log.segments:
            raise MissingSignals(f"{log.meta.get('source', 'log')}: selecting by mode/armed needs mode "
                                 "segments; the log has none")
        want = {m.upper() for m in modes} if modes is not None else None
        base = [((g.t_start_s, g.t_end_s), g.mode) for g in log.segments
                if (want is None or g.mode.upper() in want) and (armed is None or g.armed == armed)]
    if airborne is not None:
        air = airborne_intervals(log)
        if not airborne:
            air = _intersect(_complement(air, lo, hi), [(lo, hi)])
        base = [(iv, m) for (b, m) in base for iv in _intersect([b], air)]
    return base


def _complement(iv: list[Interval], lo: float, hi: float) -> list[Interval]:
    out, cur = [], lo
    for a, b in _merge(iv):
        if a > cur:
            out.append((cur, a))
        cur = max(cur, b)
    if hi > cur:
        out.append((cur, hi))
    return out


# ---------------------------------------------------------------- resampling


def align(log: FlightLog, rate_hz: float, signals: Sequence[str], max_gap_s: float = 0.1,
          commands: Iterable[str] | None = None, modes: Iterable[str] | None = None,
          airborne: bool | None = None, min_duration_s: float = 0.0) -> list[AlignedSegment]:
    """Resample `signals` to `rate_hz` on every interval where all of them are present.

    commands: signals to hold (zero-order); default: the *_ref_* command signals among
    `signals`. modes / airborne: as in `select`. Segments shorter than min_duration_s
    (or of fewer than 2 samples) are dropped.
    """
    if not rate_hz > 0:
        raise ValueError("rate_hz must be > 0")
    signals = list(dict.fromkeys(signals))
    log.require(signals, "alignment")
    held = set(COMMANDS if commands is None else commands) & set(signals)
    keep = select(log, modes, airborne) if (modes is not None or airborne is not None) else [(log.t_range_s, None)]
    valid = [(log.t_range_s[0], log.t_range_s[1])]
    for name in signals:
        valid = _intersect(valid, coverage(log.series[name].t_s, max_gap_s))
    out: list[AlignedSegment] = []
    for iv, mode in keep:
        for lo, hi in _intersect(valid, [iv]):
            k0, k1 = math.ceil(lo * rate_hz - 1e-9), math.floor(hi * rate_hz + 1e-9)
            if k1 - k0 + 1 < 2 or (k1 - k0) / rate_hz < min_duration_s:
                continue
            t = np.arange(k0, k1 + 1) / rate_hz
            t = t[(t >= lo) & (t <= hi)]  # guard the ends against rounding
            if t.size < 2:
                continue
            cols = {n: (hold(log.series[n].t_s, log.series[n].v, t) if n in held
                        else interpolate(log.series[n].t_s, log.series[n].v, t, n in WRAPPING_ANGLES))
                    for n in signals}
            out.append(AlignedSegment(t, cols, mode))
    return out


def hold(t_src: np.ndarray, v_src: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Zero-order hold: the last sample at or before each t (causal).

    A sample within 1 ns after t counts as at t: float time stamps (k * 0.05) land a few ulp
    off the grid, and log clocks are µs at best.
    """
    idx = np.searchsorted(t_src, t + 1e-9, side="right") - 1
    return v_src[np.clip(idx, 0, len(v_src) - 1)]


def interpolate(t_src: np.ndarray, v_src: np.ndarray, t: np.ndarray, wrapping: bool = False) -> np.ndarray:
    if not wrapping:
        return np.interp(t, t_src, v_src)
    return frames.wrap_pi_array(np.interp(t, t_src, np.unwrap(v_src)))


def concatenate(segments: Sequence[AlignedSegment], names: Sequence[str]) -> np.ndarray:
    """Rows of all segments stacked (for fitting static maps; dynamics must use segments)."""
    if not segments:
        return np.zeros((0, len(names)))
    return np.concatenate([s.matrix(names) for s in segments], axis=0)
