"""One flight-log type for every source: named series, always SI, world NED / body FRD.

Readers (tlog, ULog, DataFlash, CSV + column map, synthetic flights) produce a `FlightLog`;
alignment turns it into fixed-rate arrays for identification. Each signal is a `Series`
with its own time base, because sources log signals at different rates.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, NamedTuple

import numpy as np

# Canonical signal names -> (unit, meaning). Everything a reader produces uses these.
SIGNALS: dict[str, tuple[str, str]] = {
    # pilot commands (the identified subsystems' inputs)
    "roll_ref_rad": ("rad", "roll reference"),
    "pitch_ref_rad": ("rad", "pitch reference"),
    "yaw_rate_ref_rad_s": ("rad/s", "yaw-rate reference"),
    "thrust_ref_norm": ("1", "normalised collective thrust command 0..1"),
    # attitude and rates (body FRD in world NED, ZYX Euler)
    "roll_rad": ("rad", "roll"),
    "pitch_rad": ("rad", "pitch"),
    "yaw_rad": ("rad", "yaw"),
    "p_rad_s": ("rad/s", "body roll rate"),
    "q_rad_s": ("rad/s", "body pitch rate"),
    "r_rad_s": ("rad/s", "body yaw rate"),
    "yaw_rate_rad_s": ("rad/s", "Euler yaw rate dψ/dt"),
    # translation (local NED)
    "x_ned_m": ("m", "north position"),
    "y_ned_m": ("m", "east position"),
    "z_ned_m": ("m", "down position"),
    "vx_ned_m_s": ("m/s", "north velocity"),
    "vy_ned_m_s": ("m/s", "east velocity"),
    "vz_ned_m_s": ("m/s", "down velocity"),
    "ax_ned_m_s2": ("m/s²", "north kinematic acceleration"),
    "ay_ned_m_s2": ("m/s²", "east kinematic acceleration"),
    "az_ned_m_s2": ("m/s²", "down kinematic acceleration"),
    # accelerometer: specific force in body FRD (≈ (0, 0, -g) in level hover)
    "fx_frd_m_s2": ("m/s²", "specific force, body x"),
    "fy_frd_m_s2": ("m/s²", "specific force, body y"),
    "fz_frd_m_s2": ("m/s²", "specific force, body z"),
    # known only in simulation (truth) or from a thrust stand
    "thrust_n": ("N", "collective rotor thrust"),
}


class MissingSignals(ValueError):
    """A log lacks signals a task needs; the message names them."""


class Series(NamedTuple):
    t_s: np.ndarray  # strictly increasing times [s], shape (n,)
    v: np.ndarray  # values, shape (n,)


@dataclass(frozen=True)
class ModeSegment:
    t_start_s: float
    t_end_s: float
    mode: str  # e.g. "MANUAL", "STABILIZE", "ALTCTL", "GUIDED"
    armed: bool


@dataclass
class FlightLog:
    series: dict[str, Series] = field(default_factory=dict)
    segments: list[ModeSegment] = field(default_factory=list)
    # source (file, reader), vehicle, frames ("world NED, body FRD" after ingest), notes
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, s in self.series.items():
            if name not in SIGNALS:
                raise ValueError(f"unknown signal {name!r}; known: {', '.join(SIGNALS)}")
            t, v = np.asarray(s.t_s, float), np.asarray(s.v, float)
            if t.ndim != 1 or t.shape != v.shape:
                raise ValueError(f"signal {name!r}: time and values must be 1-D of equal length")
            self.series[name] = Series(t, v)

    @property
    def signals(self) -> list[str]:
        return list(self.series)

    def has(self, *names: str) -> bool:
        return all(n in self.series for n in names)

    def require(self, names: Iterable[str], task: str) -> None:
        missing = [n for n in names if n not in self.series]
        if missing:
            src = self.meta.get("source", "log")
            raise MissingSignals(f"{src}: {task} needs {', '.join(missing)}; the log has "
                                 f"{', '.join(self.series) or 'no known signals'}")

    @property
    def t_range_s(self) -> tuple[float, float]:
        if not self.series:
            return (0.0, 0.0)
        return (min(float(s.t_s[0]) for s in self.series.values() if len(s.t_s)),
                max(float(s.t_s[-1]) for s in self.series.values() if len(s.t_s)))

    # -- uniform-time construction (synthetic flights, already-aligned sources) -----------
    @classmethod
    def from_columns(cls, t_s: np.ndarray, columns: dict[str, np.ndarray], meta: dict | None = None,
                     segments: list[ModeSegment] | None = None) -> "FlightLog":
        t = np.asarray(t_s, float)
        return cls({k: Series(t, np.asarray(v, float)) for k, v in columns.items()}, segments or [], meta or {})

    # -- NPZ: the project's native flight format --------------------------------------------
    def save_npz(self, path: str | Path) -> None:
        arrays: dict[str, np.ndarray] = {}
        for name, s in self.series.items():
            arrays[f"t__{name}"] = s.t_s
            arrays[f"v__{name}"] = s.v
        header = {"format": "mavquad-flight", "schema_version": 1, "meta": self.meta,
                  "units": {n: SIGNALS[n][0] for n in self.series},
                  "segments": [vars(seg) for seg in self.segments]}
        arrays["header_json"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
        with open(path, "wb") as f:
            np.savez_compressed(f, **arrays)

    @classmethod
    def load_npz(cls, path: str | Path) -> "FlightLog":
        with np.load(path, allow_pickle=False) as z:
            if "header_json" not in z:
                raise ValueError(f"{path}: not a mavquad flight (no header)")
            header = json.loads(bytes(z["header_json"]).decode())
            if header.get("format") != "mavquad-flight":
                raise ValueError(f"{path}: not a mavquad flight")
            series = {k[3:]: Series(z[k], z["v__" + k[3:]]) for k in z.files if k.startswith("t__")}
        segs = [ModeSegment(**d) for d in header.get("segments", [])]
        return cls(series, segs, header.get("meta", {}))
