"""Data-quality verdicts: what the data in hand can and cannot support, for `inspect`,
`fit` and `validate` (text and --json).

A `Verdict(level, code, message)` is one finding: level "info" (stated so a user can check
it), "warning" (the result holds but needs care) or "error" (a result from it cannot be
trusted: fit refuses unless told otherwise). Commands collect them in one list; other
checks (e.g. the fit's parameters at bounds, trivial predictors) append to the same list.

Rules here derive from the data (native rates, identified time constants, the training
range), never from one vehicle's numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ground.airborne import REST_WINDOW_S
from ground.names import ACCEL_NED, COMMANDS, INPUT, OUTPUT, SUBSYSTEMS
from ground.uniform import Uniform

LEVELS = ("info", "warning", "error")

# A signal is "upsampled" when the grid holds more than this many grid samples per logged
# one: beyond 2, most of what the fit sees is interpolation, not measurement.
UPSAMPLE_WARN_RATIO = 2.0

# Where a derived output comes from, for its native rate (the grid signal itself is not
# logged: thrust_n is -m f_z, yaw rate from body rates).
DERIVED_FROM = {"thrust_n": ("fz_frd_m_s2",), "yaw_rate_rad_s": ("r_rad_s", "yaw_rad"),
                "ax_ned_m_s2": ("fx_frd_m_s2",), "ay_ned_m_s2": ("fy_frd_m_s2",), "az_ned_m_s2": ("fz_frd_m_s2",)}


@dataclass(frozen=True)
class Verdict:
    level: str  # info | warning | error
    code: str  # stable identifier, e.g. "upsampled", "bandwidth", "input_out_of_range"
    message: str  # one line, in the user's units

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise ValueError(f"verdict level must be one of {', '.join(LEVELS)}, got {self.level!r}")

    def to_json(self) -> dict[str, str]:
        return {"level": self.level, "code": self.code, "message": self.message}


def errors(verdicts: Iterable[Verdict]) -> list[Verdict]:
    return [v for v in verdicts if v.level == "error"]


def text(verdicts: Sequence[Verdict]) -> str:
    if not verdicts:
        return "data quality: nothing to report"
    return "\n".join(["data quality:"] + [f"  {v.level.upper():8s} {v.code}: {v.message}" for v in verdicts])


def to_json(verdicts: Sequence[Verdict]) -> list[dict[str, str]]:
    return [v.to_json() for v in verdicts]


# ------------------------------------------------------------------ input (any command)


def _by_source(flights: Sequence[Uniform]) -> dict[str, list[Uniform]]:
    out: dict[str, list[Uniform]] = {}
    for f in flights:
        out.setdefault(str(f.meta.get("source", "flight")), []).append(f)
    return out


def native_rate(info: Mapping[str, Any], name: str) -> float | None:
    """The logged rate [Hz] of a grid signal (or of what it is derived from)."""
    rates = info.get("native_rate_hz") or {}
    if rates.get(name):
        return float(rates[name])
    got = [float(rates[s]) for s in DERIVED_FROM.get(name, ()) if rates.get(s)]
    return min(got) if got else None


def _ground_s(f: Uniform, air: Mapping[str, Any]) -> float:
    """Time of segment f outside the airborne intervals [s]."""
    t = f.t_s
    if t.size < 2:
        return 0.0
    inside = np.zeros(t.size, bool)
    for a, b in air.get("intervals_s") or []:
        inside |= (t >= a) & (t <= b)
    return float(np.sum(~inside)) * f.dt_s


def input_verdicts(flights: Sequence[Uniform], signals: Sequence[str] | None = None) -> list[Verdict]:
    """Per flight file: time base, segments kept, airborne source, accelerometer handling,
    and the native rate of each used signal against the grid (upsampled or not)."""
    out: list[Verdict] = []
    for src, segs in _by_source(flights).items():
        info = segs[0].meta.get("input") or {}
        rate = float(segs[0].meta.get("rate_hz", 1.0 / segs[0].dt_s if segs[0].dt_s else 0.0))
        tb = info.get("time_base") or "the file's own time stamps"
        off = float(info.get("t_offset_s", 0.0))
        out.append(Verdict("info", "time_base", f"{src}: time base {tb}; grid on time from the log start"
                           + (f" (offset {off:.6g} s subtracted)" if off else "")))
        kept = sum(f.duration_s for f in segs)
        out.append(Verdict("info", "segments", f"{src}: {len(segs)} segment(s) kept, {kept:.1f} s at {rate:g} Hz "
                           f"(selection: {info.get('selection', 'whole log')})"))
        air = info.get("airborne")
        if air is not None:
            out.append(Verdict("info", "airborne", f"{src}: airborne from {air['source']}: {air['detail']}"))
            ground_s = 0.0 if info.get("airborne_selected", True) else sum(_ground_s(f, air) for f in segs)
            # the detection's own resolution is a rest window: less is not a finding
            if ground_s >= REST_WINDOW_S:
                out.append(Verdict("warning", "ground_time", f"{src}: {ground_s:.1f} s of the {kept:.1f} s kept are on "
                                   f"the ground (airborne from {air['source']}): there the ground, not the thrust, "
                                   "holds the vehicle, and a fit maps commands it answered (--airborne leaves "
                                   "them out)"))
        acc = info.get("accelerometer")
        if acc:
            if acc.get("bias_m_s2") is not None:
                b = ", ".join(f"{x:+.3f}" for x in acc["bias_m_s2"])
                out.append(Verdict("info", "accel_bias", f"{src}: accelerometer bias ({b}) m/s² removed, "
                                   f"estimated from {acc['bias_from']}"))
            else:
                out.append(Verdict("info", "accel_bias", f"{src}: {acc['bias_from']}"))
            if acc.get("anti_alias"):
                out.append(Verdict("info", "anti_alias", f"{src}: specific force anti-alias filtered: "
                                   f"{acc['anti_alias']}"))
        names = [n for n in (signals if signals is not None else segs[0].cols) if n in segs[0].cols]
        ups, listed = [], []
        for n in names:
            r = native_rate(info, n)
            if r is None:
                continue
            listed.append(f"{n} {r:.3g}")
            # a command is held between its samples, as the autopilot held it: upsampling it
            # makes nothing up (how sparse it may be is sampling_verdicts' question)
            if n not in COMMANDS and rate / r > UPSAMPLE_WARN_RATIO:
                ups.append(f"{n} {r:.3g} Hz")
        if listed:
            out.append(Verdict("info", "native_rates", f"{src}: logged rates [Hz] of the signals used (grid "
                               f"{rate:g} Hz): {', '.join(listed)}"))
        if ups:
            out.append(Verdict("warning", "upsampled", f"{src}: logged slower than the {rate:g} Hz grid "
                               f"(most grid samples are interpolated): {', '.join(ups)}"))
    return out


def sampling_verdicts(flights: Sequence[Uniform], max_delay_s: float, methods: Mapping[str, str] | None = None,
                      thrust_pm: str = "static") -> list[Verdict]:
    """Before a fit: a subsystem whose command or response is logged more sparsely than the
    dead-time search range (0..max_delay_s) cannot place its delay: refused. Only what is
    fitted and has a delay to place is asked: not a subsystem set to 'none', and not thrust
    while its process model is a static gain (the thesis's map: no delay, a held command
    maps as well at 2 Hz as at 200 Hz)."""
    out = []
    methods = methods or {}
    for sub in SUBSYSTEMS:
        if methods.get(sub) == "none" or (sub == "thrust" and thrust_pm == "static"):
            continue
        worst = None
        for f in flights:
            info = f.meta.get("input") or {}
            for n in (INPUT[sub], OUTPUT[sub]):
                r = native_rate(info, n)
                if r and (worst is None or r < worst[0]):
                    worst = (r, n)
        if worst is not None and 1.0 / worst[0] > max_delay_s:
            out.append(Verdict("error", "sparse_samples",
                               f"{sub}: {worst[1]} is logged at {worst[0]:.3g} Hz, one sample per {1 / worst[0]:.3g} s: "
                               f"coarser than the dead times searched (0..{max_delay_s:g} s), so delay and lag "
                               f"cannot be identified (--{sub.replace('_', '-')} none keeps the base model's)"))
    return out


def bandwidth_verdicts(flights: Sequence[Uniform], fits: Mapping[str, Mapping[str, float]]) -> list[Verdict]:
    """After a fit: an identified first-order loop (tp_s, td_s) whose bandwidth 1/(2π Tp) lies
    above the Nyquist frequency of its signals' native rate, or whose whole response (Td + Tp)
    is over between two logged samples: the samples cannot show the lag, so Tp is not
    determined. A warning, not a refusal: the model is then a delayed gain, which predicts
    what the samples do show (data too sparse for the delay search is refused before the fit,
    sampling_verdicts)."""
    out = []
    for sub, p in fits.items():
        tp, td = p.get("tp_s"), p.get("td_s", 0.0)
        if tp is None or not tp > 0:
            continue
        rates = [r for f in flights for n in (INPUT[sub], OUTPUT[sub])
                 if (r := native_rate(f.meta.get("input") or {}, n))]
        if not rates:
            continue
        fn = min(rates)
        bw = 1.0 / (2 * math.pi * tp)
        if bw > fn / 2:
            out.append(Verdict("warning", "bandwidth", f"{sub}: identified time constant {tp:.3g} s (bandwidth "
                               f"{bw:.3g} Hz) is above the Nyquist frequency {fn / 2:.3g} Hz of its {fn:.3g} Hz "
                               "signals: the samples cannot show the lag (Tp not determined)"))
        elif 1.0 / fn > tp + td:
            out.append(Verdict("warning", "bandwidth", f"{sub}: the identified response (delay {td:.3g} s + time "
                               f"constant {tp:.3g} s) is over within one {1 / fn:.3g} s sample of its signals"))
    return out


def mass_verdict(mass_kg: float, source: str, thrust_from_accelerometer: bool) -> Verdict:
    if source == "default" and thrust_from_accelerometer:
        return Verdict("warning", "mass", f"mass unknown, {mass_kg:g} kg assumed: thrust [N] = -m f_z is scaled "
                       "by it (pass --mass-kg)")
    return Verdict("info", "mass", f"mass {mass_kg:g} kg ({source})")


# ------------------------------------------------------------------ validation


def command_ranges(flights: Sequence[Uniform]) -> dict[str, tuple[float, float]]:
    """[min, max] of each command over the flights (what a model was trained on)."""
    out = {}
    for sub in SUBSYSTEMS:
        vals = [f.cols[INPUT[sub]] for f in flights if f.has(INPUT[sub])]
        if vals:
            v = np.concatenate(vals)
            out[INPUT[sub]] = (float(np.min(v)), float(np.max(v)))
    return out


def range_verdicts(trained: Mapping[str, Sequence[float]], flights: Sequence[Uniform]) -> list[Verdict]:
    """Validation commands outside the range the model was trained on (extrapolation)."""
    if not trained:
        return [Verdict("info", "input_range", "the model stores no training range (fitted by an older "
                        "mavquad): extrapolation not checked")]
    out = []
    for name, (lo, hi) in trained.items():
        vals = [f.cols[name] for f in flights if f.has(name)]
        if not vals:
            continue
        v = np.concatenate(vals)
        outside = (v < lo) | (v > hi)
        if outside.any():
            out.append(Verdict("warning", "input_out_of_range",
                               f"{name}: {100 * outside.mean():.1f} % of the validation samples lie outside the "
                               f"training range [{lo:.4g}, {hi:.4g}] (validation: [{v.min():.4g}, {v.max():.4g}]): "
                               "the model extrapolates there"))
    return out


def acceleration_baseline(flights: Sequence[Uniform]) -> dict[str, float] | None:
    """Table II's trivial baseline: the RMSE of predicting zero acceleration (the RMS of the
    measured acceleration); a model must beat it to have explained anything."""
    if not flights or not all(f.has(a) for f in flights for a in ACCEL_NED):
        return None
    m = np.vstack([f.matrix(ACCEL_NED) for f in flights])
    return {a[:2]: float(np.sqrt(np.mean(m[:, i] ** 2))) for i, a in enumerate(ACCEL_NED)}
