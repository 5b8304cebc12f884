"""Excitation signals for identification experiments (thesis §III experiment design).

Each function returns samples on a uniform grid t = k / rate_hz, k = 0..n-1, zero-mean
around 0 and bounded by `amplitude` unless said otherwise. Randomness comes from an injected
numpy Generator.
"""

from __future__ import annotations

import math

import numpy as np


def _n(duration_s: float, rate_hz: float) -> int:
    return int(round(duration_s * rate_hz))


def steps(duration_s: float, rate_hz: float, amplitude: float, hold_s: float) -> np.ndarray:
    """0, +A, 0, -A, ... each held hold_s."""
    k = np.arange(_n(duration_s, rate_hz))
    phase = (k / rate_hz // hold_s).astype(int) % 4
    return amplitude * np.choose(phase, [0.0, 1.0, 0.0, -1.0])


def doublets(duration_s: float, rate_hz: float, amplitude: float, width_s: float, gap_s: float) -> np.ndarray:
    """+A for width, -A for width, then 0 for gap; repeated."""
    k = np.arange(_n(duration_s, rate_hz))
    tt = (k / rate_hz) % (2 * width_s + gap_s)
    return np.where(tt < width_s, amplitude, np.where(tt < 2 * width_s, -amplitude, 0.0))


def prbs(duration_s: float, rate_hz: float, amplitude: float, min_hold_s: float,
         rng: np.random.Generator) -> np.ndarray:
    """Random binary ±A, switching only at multiples of min_hold_s (50 % chance each)."""
    n = _n(duration_s, rate_hz)
    per = max(1, int(round(min_hold_s * rate_hz)))
    slots = math.ceil(n / per)
    flips = rng.random(slots) < 0.5
    level = np.where(np.cumsum(flips) % 2 == 0, 1.0, -1.0)
    return amplitude * np.repeat(level, per)[:n]


def chirp(duration_s: float, rate_hz: float, amplitude: float, f0_hz: float, f1_hz: float) -> np.ndarray:
    """Linear-frequency sweep f0 -> f1."""
    t = np.arange(_n(duration_s, rate_hz)) / rate_hz
    rate = (f1_hz - f0_hz) / max(duration_s, 1e-9)
    return amplitude * np.sin(2 * np.pi * (f0_hz * t + 0.5 * rate * t * t))


def multisine(duration_s: float, rate_hz: float, amplitude: float, f_lo_hz: float, f_hi_hz: float,
              n_tones: int, rng: np.random.Generator) -> np.ndarray:
    """Sum of log-spaced tones with random phases, scaled so the peak is amplitude."""
    t = np.arange(_n(duration_s, rate_hz)) / rate_hz
    f = np.geomspace(f_lo_hz, f_hi_hz, n_tones)
    ph = rng.uniform(0.0, 2 * np.pi, n_tones)
    x = np.sin(2 * np.pi * f[None, :] * t[:, None] + ph[None, :]).sum(axis=1)
    peak = np.max(np.abs(x))
    return amplitude * x / peak if peak > 0 else x


def smoothed_random(duration_s: float, rate_hz: float, amplitude: float, hold_s: float,
                    rng: np.random.Generator) -> np.ndarray:
    """Uniform random levels held hold_s each, joined by cosine ramps over half the hold:
    a pilot-like sequence with both steady parts and transitions."""
    n = _n(duration_s, rate_hz)
    per = max(2, int(round(hold_s * rate_hz)))
    slots = math.ceil(n / per) + 1
    levels = rng.uniform(-amplitude, amplitude, slots)
    out = np.empty(slots * per)
    ramp = per // 2
    w = 0.5 - 0.5 * np.cos(np.pi * np.arange(ramp) / ramp)
    prev = 0.0
    for i, lv in enumerate(levels):
        seg = np.full(per, lv)
        seg[:ramp] = prev + (lv - prev) * w
        out[i * per:(i + 1) * per] = seg
        prev = lv
    return out[:n]
