"""The thesis's modified PID (eq. 10): u = Kp e + Ki ∫e dt - Kd dy/dt.

The derivative acts on the measurement y, not on the error, so a step in the reference
does not kick the actuators. Anti-windup: the integral is clamped to ±i_limit and frozen
while the output is saturated in the direction the error would push it, and it only
integrates inside an optional error zone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from models.schema import Fields


@dataclass(frozen=True)
class PidGains:
    kp: float
    ki: float = 0.0
    kd: float = 0.0
    i_limit: float = math.inf  # bound on Ki ∫e (output units)
    out_limit: float = math.inf  # bound on |u|
    i_zone: float = math.inf  # integrate only while |e| < i_zone (no wind-up during big moves)

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "i_limit", "out_limit", "i_zone"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or math.isnan(v) or v < 0.0:
                raise ValueError(f"PidGains.{name} must be a number >= 0, got {v!r}")

    def to_dict(self) -> dict[str, float]:
        d = {"kp": self.kp, "ki": self.ki, "kd": self.kd}
        if math.isfinite(self.i_limit):
            d["i_limit"] = self.i_limit
        if math.isfinite(self.out_limit):
            d["out_limit"] = self.out_limit
        if math.isfinite(self.i_zone):
            d["i_zone"] = self.i_zone
        return {k: float(v) for k, v in d.items()}

    @classmethod
    def from_fields(cls, fl: Fields) -> "PidGains":
        g = cls(
            kp=fl.get_float("kp", min=0.0),
            ki=fl.get_float("ki", 0.0, min=0.0),
            kd=fl.get_float("kd", 0.0, min=0.0),
            i_limit=fl.get_float("i_limit", math.inf, min=0.0) if fl.has("i_limit") else math.inf,
            out_limit=fl.get_float("out_limit", math.inf, positive=True) if fl.has("out_limit") else math.inf,
            i_zone=fl.get_float("i_zone", math.inf, positive=True) if fl.has("i_zone") else math.inf,
        )
        fl.done()
        return g


class Pid:
    """Stateful PID; `update` is called once per control step."""

    __slots__ = ("g", "integral", "_y_prev")

    def __init__(self, gains: PidGains):
        self.g = gains
        self.integral = 0.0  # Ki ∫e dt, in output units
        self._y_prev: float | None = None

    def reset(self) -> None:
        self.integral = 0.0
        self._y_prev = None

    def update(self, ref: float, y: float, dt: float, dy_dt: float | None = None,
               integrate: bool = True) -> float:
        """One step. dy_dt: the measurement's derivative when known (e.g. a gyro); else differenced."""
        g = self.g
        e = ref - y
        if dy_dt is None:
            dy_dt = 0.0 if self._y_prev is None or dt <= 0.0 else (y - self._y_prev) / dt
        self._y_prev = y
        u_pd = g.kp * e - g.kd * dy_dt
        if integrate and g.ki > 0.0 and abs(e) < g.i_zone:
            i_new = self.integral + g.ki * e * dt
            # max(-lim, min(lim, i_new)) spelled out: the same result (NaN, ±0 included)
            # without two builtin calls on the controllers' per-tick path
            lim = g.i_limit
            i_new = i_new if i_new < lim else lim
            i_new = i_new if i_new > -lim else -lim
            u_try = u_pd + i_new
            # conditional integration: don't wind further into a saturated output
            if not (abs(u_try) > g.out_limit and (u_try > 0.0) == (e > 0.0)):
                self.integral = i_new
        u = u_pd + self.integral
        lim = g.out_limit
        return lim if u > lim else -lim if u < -lim else u
