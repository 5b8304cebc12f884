"""Where model and flight disagree: per-signal residuals, by regime and by frequency band.

Regimes are the variables effects depend on: speed (drag, wind), height above ground
(ground effect), tilt (attitude bias, thrust-axis errors), thrust level (thrust curve) and
time into the flight (battery sag). For each signal and regime the samples are cut into
quantile bins; the correlation ratio η² of the residual's *magnitude* |r| (share of its
variance explained by the bin means; the magnitude, because e.g. drag changes sign with the
direction of flight while its size grows with speed) says how strongly the residual
concentrates in that regime, and the per-bin RMS says where. Frequency bands (Welch spectrum of the residual) separate slow biases (wind,
sag) from fast dynamics (lag, delay).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import welch

from ground.discrepancy.simulate import SIGNALS, FlightData, Prediction, residual

BANDS_HZ = ((0.0, 0.2), (0.2, 1.0), (1.0, 3.0), (3.0, float("inf")))
REGIMES = ("speed_m_s", "height_m", "tilt_rad", "thrust_norm", "time_s")


def regime_values(data: FlightData) -> dict[str, np.ndarray]:
    out = {"tilt_rad": np.arccos(np.clip(np.cos(data.euler_rad[:, 0]) * np.cos(data.euler_rad[:, 1]), -1, 1)),
           "thrust_norm": data.cmd[:, 3], "time_s": data.t_s - data.t_s[0]}
    if data.has_velocity:
        out["speed_m_s"] = np.linalg.norm(data.vel_ned_m_s, axis=1)
    if data.has_height:
        out["height_m"] = data.height_m
    return out


@dataclass
class Localisation:
    rmse: dict[str, float]
    by_regime: dict[str, dict[str, dict]]  # regime -> signal -> {eta2, bin_edges, bin_rms}
    bands: dict[str, list[float]]  # signal -> share of residual power per band
    top: list[tuple[str, str, float]]  # (signal, regime, η²), strongest first

    def to_dict(self) -> dict:
        return {"rmse": self.rmse, "by_regime": self.by_regime, "bands_hz": [list(b) for b in BANDS_HZ],
                "band_power_share": self.bands, "strongest": [list(t) for t in self.top]}


def rmse(data: FlightData, pred: Prediction) -> dict[str, float]:
    r = residual(data, pred)[pred.valid]
    return {s: float(np.sqrt(np.mean(r[:, j] ** 2))) for j, s in enumerate(SIGNALS)}


def localise(data: FlightData, pred: Prediction, bins: int = 5) -> Localisation:
    r = residual(data, pred)
    v = pred.valid
    by: dict[str, dict[str, dict]] = {}
    top = []
    for name, x in regime_values(data).items():
        xv = x[v]
        edges = np.unique(np.quantile(xv, np.linspace(0, 1, bins + 1)))
        if edges.size < 3:
            continue
        which = np.clip(np.searchsorted(edges, xv, side="right") - 1, 0, edges.size - 2)
        by[name] = {}
        for j, s in enumerate(SIGNALS):
            y = np.abs(r[v, j])
            var = float(np.var(y))
            means = np.array([y[which == b].mean() if np.any(which == b) else 0.0 for b in range(edges.size - 1)])
            counts = np.array([np.sum(which == b) for b in range(edges.size - 1)])
            eta2 = float(np.sum(counts * (means - y.mean()) ** 2) / (y.size * var)) if var > 0 else 0.0
            bin_rms = [float(np.sqrt(np.mean(y[which == b] ** 2))) if counts[b] else 0.0
                       for b in range(edges.size - 1)]
            by[name][s] = {"eta2": eta2, "bin_edges": edges.tolist(), "bin_rms": bin_rms}
            top.append((s, name, eta2))
    top.sort(key=lambda t: -t[2])
    bands = {}
    fs = 1.0 / data.dt_s
    seg = data.seg
    longest = max(np.unique(seg), key=lambda s: np.sum(seg == s))
    m = (seg == longest) & v
    for j, s in enumerate(SIGNALS):
        y = r[m, j]
        if y.size < 16:
            bands[s] = [float("nan")] * len(BANDS_HZ)
            continue
        f, pxx = welch(y, fs=fs, nperseg=min(512, y.size), detrend=False)  # keep biases: they are findings
        total = float(np.sum(pxx)) or 1.0
        bands[s] = [float(np.sum(pxx[(f >= lo) & (f < hi)]) / total) for lo, hi in BANDS_HZ]
    return Localisation(rmse(data, pred), by, bands, top[:8])
