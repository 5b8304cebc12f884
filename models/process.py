"""Process models (thesis §III): first order plus dead time and static gain.

    FOPDT:  Tp dy/dt = -y + K u(t - Td) + bias     G(s) = K e^(-Td s) / (1 + Tp s)
    static: y = K u + bias

The input is held between samples (zero-order hold, as a pilot command is). Discretising
exactly at a sample time dt with Td = n dt + τ (n integer, 0 <= τ < dt): during the first τ
of an interval the delayed input is still u[k-n-1], for the rest it is u[k-n], so

    y[k+1] = a y[k] + b0 u[k-n] + b1 u[k-n-1] + (1 - a) bias,
    a = e^(-dt/Tp),  b0 = K (1 - e^(-(dt-τ)/Tp)),  b1 = K (e^(-(dt-τ)/Tp) - a).

This is exact for any dt, so the identified continuous model can be flown at the emulator's
rate (400 Hz) although it was fitted at 100 Hz. `bias` absorbs trims (a real vehicle's
attitude estimate rarely sits at exactly zero for a zero reference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from models.schema import Fields


class FopdtDiscrete(NamedTuple):
    a: float
    b0: float  # weight of u[k-n]
    b1: float  # weight of u[k-n-1] (fractional part of the delay)
    c: float  # (1 - a) bias
    n: int  # whole samples of delay


@dataclass(frozen=True)
class Fopdt:
    k: float  # steady-state gain [output unit / input unit]
    tp_s: float  # time constant [s], > 0
    td_s: float  # dead time [s], >= 0
    bias: float = 0.0  # steady output for zero input [output unit]

    def __post_init__(self) -> None:
        for name in ("k", "tp_s", "td_s", "bias"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"Fopdt.{name} must be finite")
        if not self.tp_s > 0.0:
            raise ValueError(f"Fopdt.tp_s must be > 0, got {self.tp_s!r}")
        if self.td_s < 0.0:
            raise ValueError(f"Fopdt.td_s must be >= 0, got {self.td_s!r}")

    def discretise(self, dt_s: float) -> FopdtDiscrete:
        if not dt_s > 0.0:
            raise ValueError(f"dt must be > 0, got {dt_s!r}")
        n = int(math.floor(self.td_s / dt_s + 1e-12))
        tau = max(self.td_s - n * dt_s, 0.0)
        a = math.exp(-dt_s / self.tp_s)
        e = math.exp(-(dt_s - tau) / self.tp_s)
        return FopdtDiscrete(a, self.k * (1.0 - e), self.k * (e - a), (1.0 - a) * self.bias, n)

    def steady_input(self, y: float) -> float:
        """The constant input that holds the output at y."""
        return (y - self.bias) / self.k if self.k != 0.0 else 0.0

    def simulate(self, u: np.ndarray, dt_s: float, y0: float, u_before: float | None = None) -> np.ndarray:
        """Free-run response to samples u (held), starting at y0; inputs before the first
        sample are `u_before` (default u[0])."""
        u = np.asarray(u, float)
        d = self.discretise(dt_s)
        pre = float(u[0]) if u_before is None else float(u_before)
        padded = np.concatenate([np.full(d.n + 1, pre), u])
        # w[k] = b0 u[k-n] + b1 u[k-n-1] + c, for k = 0..len(u)-1
        w = d.b0 * padded[1:1 + len(u)] + d.b1 * padded[0:len(u)] + d.c
        from scipy.signal import lfilter  # here: scipy.signal costs ~0.3 s to import, the emulator never needs it

        z, _ = lfilter([1.0], [1.0, -d.a], w, zi=[d.a * y0])
        return np.concatenate([[y0], z[:-1]])

    def stepper(self, dt_s: float, y0: float = 0.0) -> "FopdtStepper":
        return FopdtStepper(self, dt_s, y0)

    def to_dict(self) -> dict[str, Any]:
        return {"type": "fopdt", "k": float(self.k), "tp_s": float(self.tp_s), "td_s": float(self.td_s),
                "bias": float(self.bias)}

    @classmethod
    def from_fields(cls, fl: Fields) -> "Fopdt":
        fl.get_str("type", choices=("fopdt",))
        m = cls(fl.get_float("k"), fl.get_float("tp_s", positive=True), fl.get_float("td_s", min=0.0),
                fl.get_float("bias", 0.0))
        fl.done()
        return m


class FopdtStepper:
    """The exact discrete FOPDT at a fixed dt, one sample at a time (the emulator's path).

    Plain floats and a ring buffer of past inputs: no numpy in the per-step cost.
    """

    __slots__ = ("model", "dt_s", "_d", "_buf", "_head", "y")

    def __init__(self, model: Fopdt, dt_s: float, y0: float = 0.0):
        self.model = model
        self.dt_s = dt_s
        self._d = model.discretise(dt_s)
        self.reset(y0)

    def reset(self, y0: float, u_before: float | None = None) -> None:
        self.y = float(y0)
        u = self.model.steady_input(y0) if u_before is None else float(u_before)
        self._buf = [u] * (self._d.n + 2)
        self._head = 0  # index of the newest input

    def step(self, u: float) -> float:
        """Hold u for one dt; returns the output at the end of the interval."""
        a, b0, b1, c, n = self._d
        buf = self._buf
        size = len(buf)
        self._head = h = (self._head + 1) % size
        buf[h] = u
        self.y = y = a * self.y + b0 * buf[(h - n) % size] + b1 * buf[(h - n - 1) % size] + c
        return y


@dataclass(frozen=True)
class StaticGain:
    k: float
    bias: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k) and math.isfinite(self.bias)):
            raise ValueError("StaticGain.k and bias must be finite")

    def simulate(self, u: np.ndarray, dt_s: float = 0.0, y0: float = 0.0, u_before: float | None = None) -> np.ndarray:
        return self.k * np.asarray(u, float) + self.bias

    def steady_input(self, y: float) -> float:
        return (y - self.bias) / self.k if self.k != 0.0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"type": "static", "k": float(self.k), "bias": float(self.bias)}

    @classmethod
    def from_fields(cls, fl: Fields) -> "StaticGain":
        fl.get_str("type", choices=("static",))
        m = cls(fl.get_float("k"), fl.get_float("bias", 0.0))
        fl.done()
        return m
