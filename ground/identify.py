"""Identification library: flights -> subsystem data -> fitted process models, ARX, GP-NARX.

Works on uniformly sampled arrays (`Uniform`); `uniform_from_log` adapts any FlightLog.
Process models are fitted by minimising the *free-run simulation* error (the model is run
from the first measured output on the measured inputs only), not the one-step error: that
is what the emulator will do with them and what validation reports.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

import numpy as np
from scipy.optimize import least_squares

from ground.flightlog import MissingSignals
from models.arx import Arx
from models.process import Fopdt, StaticGain
from models.vehicle import GRAVITY_M_S2 as GRAVITY

from ground.quality import Verdict
from ground.thrust_map import (IDLE_SIGMAS, flown_hover, gp_zero_command_thrust, hover_verdict, physical_thrust_map,
                               slope_is_shown, zero_command_thrust)
from ground.names import COMMANDS, INPUT, OUTPUT, SUBSYSTEMS, UNIT  # noqa: F401 (shared names, re-exported)
# The grid type and its builders live in ground.uniform (shared with align and the loaders);
# re-exported so `from ground.identify import Uniform, ...` keeps working.
from ground.uniform import Uniform, derive_signals, same_sample_time, uniform_from_log  # noqa: F401

GP_MEANS = ("zero", "arx", "pm")  # the GP-NARX prior means fit_gp offers

Progress = Callable[[str], None]


def stderr_progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def no_progress(msg: str) -> None:
    pass


def subsystem_io(flights: Sequence[Uniform], sub: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """(input, output) arrays of one subsystem from every flight that has both signals."""
    out = []
    for f in flights:
        if f.has(INPUT[sub]) and f.has(OUTPUT[sub]):
            out.append((f.cols[INPUT[sub]], f.cols[OUTPUT[sub]]))
    if not out:
        raise MissingSignals(f"{sub}: no flight has both {INPUT[sub]} and {OUTPUT[sub]}")
    return out


# ------------------------------------------------------------------ metrics


def rmse(y_hat: np.ndarray, y: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(y_hat) - np.asarray(y)) ** 2)))


def fit_percent(y_hat: np.ndarray, y: np.ndarray) -> float:
    """NRMSE fit (MATLAB `compare`): 100 (1 - |y - ŷ| / |y - mean(y)|)."""
    y, y_hat = np.asarray(y, float), np.asarray(y_hat, float)
    den = np.linalg.norm(y - y.mean())
    return float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / den)) if den > 0 else float("nan")


# ------------------------------------------------------------------ process models


@dataclass(frozen=True)
class PmFit:
    model: Fopdt | StaticGain
    stderr: dict[str, float]  # 1-σ of each parameter (white-residual assumption: optimistic)
    rmse: float  # free-run, identification data
    fit_pct: float
    # parameters that ended on a bound of the search box: name -> "lower 0.001" / "upper 10"
    # (the data did not determine them; their stderr is meaningless)
    at_bounds: dict[str, str] = field(default_factory=dict)


def simulate_pm(model: Fopdt | StaticGain, u: np.ndarray, y: np.ndarray, dt_s: float) -> np.ndarray:
    """Free-run from the first measured output."""
    return model.simulate(u, dt_s, float(y[0]))


def _xcorr_delay(data, dt_s: float, max_delay_s: float) -> float:
    """Dead time from the peak of the cross-correlation of the input and output increments
    (increments: a slow trim or drift does not pull the peak)."""
    n_max = max(0, int(max_delay_s / dt_s))
    best, best_c = 0, -math.inf
    for n in range(n_max + 1):
        c = 0.0
        for u, y in data:
            du, dy = np.diff(u), np.diff(y)
            if len(du) > n + 1:
                c += float(np.dot(du[: len(du) - n], dy[n:]))
        if c > best_c:
            best, best_c = n, c
    return best * dt_s


def _linear_kb(data, dt_s: float, tp_s: float, td_s: float, fit_bias: bool) -> tuple[float, float, float]:
    """For a fixed lag and dead time the free run is linear in K and the bias: their least
    squares values and the cost (variable projection of the FOPDT fit)."""
    unit_k = Fopdt(1.0, tp_s, td_s, 0.0)
    unit_b = Fopdt(0.0, tp_s, td_s, 1.0)
    free0 = Fopdt(0.0, tp_s, td_s, 0.0)
    cols, rhs = [], []
    for u, y in data:
        su = unit_k.simulate(u, dt_s, 0.0)
        s0 = free0.simulate(u, dt_s, float(y[0]))
        cols.append(np.column_stack([su, unit_b.simulate(u, dt_s, 0.0)]) if fit_bias else su[:, None])
        rhs.append(y - s0)
    a, r = np.vstack(cols), np.concatenate(rhs)
    th, *_ = np.linalg.lstsq(a, r, rcond=None)
    res = a @ th - r
    return float(th[0]), float(th[1]) if fit_bias else 0.0, float(res @ res)


def fit_fopdt(data: Sequence[tuple[np.ndarray, np.ndarray]], dt_s: float, max_delay_s: float = 0.4,
              tp_bounds_s: tuple[float, float] = (1e-3, 10.0), fit_bias: bool = True) -> PmFit:
    """K, Tp, Td (and a bias) minimising the free-run error over all segments.

    Starts: a grid over Tp (log-spaced over the bounds) and Td (the cross-correlation
    delay and an even grid up to max_delay_s), K and bias by linear least squares at each
    grid point (exact for the free run), the best few refined jointly. The gain is boxed
    by the data: at most 10x the output/input spread ratio (a gain the data could not show).
    A parameter that ends on a box bound is reported in PmFit.at_bounds.
    """
    data = [(np.asarray(u, float), np.asarray(y, float)) for u, y in data]
    data = [(u, y) for u, y in data if len(y) > 2]
    if not data:
        raise ValueError("FOPDT fit: no record longer than 2 samples")
    u_all = np.concatenate([u for u, _ in data])
    y_all = np.concatenate([y for _, y in data])
    su, sy = float(np.std(u_all)), float(np.std(y_all))
    if not su > 0:
        raise ValueError("FOPDT fit: the input is constant (no excitation to identify a response from)")
    tp_lo, tp_hi = tp_bounds_s
    k_lim = 10.0 * max(sy, 1e-9) / su
    y_span = max(float(np.max(np.abs(y_all))), 1e-6)
    lb = [-k_lim, math.log(tp_lo), 0.0, -10 * y_span]
    ub = [k_lim, math.log(tp_hi), max_delay_s, 10 * y_span]
    td_x = min(_xcorr_delay(data, dt_s, max_delay_s), max_delay_s)
    tds = sorted({td_x, *(float(v) for v in np.linspace(0.0, max_delay_s, 9))})
    tps = np.geomspace(tp_lo, tp_hi, 13)
    grid = []
    for td in tds:
        for tp in tps:
            k, b, cost = _linear_kb(data, dt_s, float(tp), td, fit_bias)
            grid.append((cost, k, float(tp), td, b))
    grid.sort(key=lambda g: g[0])
    free = [0, 1, 2, 3] if fit_bias else [0, 1, 2]

    def unpack(x) -> Fopdt:
        return Fopdt(k=x[0], tp_s=math.exp(x[1]), td_s=x[2], bias=x[3] if fit_bias else 0.0)

    def resid_free(xf) -> np.ndarray:
        m = unpack([*xf, 0.0] if not fit_bias else xf)
        return np.concatenate([m.simulate(u, dt_s, y[0]) - y for u, y in data])

    lbf, ubf = [lb[i] for i in free], [ub[i] for i in free]
    eps = [1e-9 * (h - l) for l, h in zip(lbf, ubf)]
    best = None
    # dead time and lag trade off (several local minima): refine the best distinct grid starts
    for cost, k, tp, td, b in grid[:4]:
        x0 = [k, math.log(tp), td, b][: len(free)]
        x0 = np.clip(x0, [l + e for l, e in zip(lbf, eps)], [h - e for h, e in zip(ubf, eps)])
        r = least_squares(resid_free, x0, bounds=(lbf, ubf), x_scale="jac", diff_step=1e-4)
        if best is None or r.cost < best.cost:
            best = r
    x = [float(v) for v in best.x] + ([] if fit_bias else [0.0])
    model = unpack(x)
    names = ["k", "tp_s", "td_s", "bias"]
    at_bounds, pinned = {}, set()
    for j, i in enumerate(free):
        tol = 1e-4 * (ub[i] - lb[i])
        shown = math.exp if i == 1 else float
        if x[i] - lb[i] <= tol:
            pinned.add(j)
            # Td = 0 is the physical limit (no dead time), not a box the data pushed against
            if i != 2:
                at_bounds[names[i]] = f"lower {shown(lb[i]):.4g}"
        elif ub[i] - x[i] <= tol:
            pinned.add(j)
            at_bounds[names[i]] = f"upper {shown(ub[i]):.4g}"
    # the covariance of the parameters inside the box (one on a bound has no 1-sigma: inf)
    inside = [j for j in range(len(free)) if j not in pinned]
    se_in = _stderr(best.jac[:, inside], best.fun, len(inside)) if inside else []
    se = [math.inf] * len(free)
    for j, v in zip(inside, se_in):
        se[j] = v
    stderr = {names[i]: se[j] * model.tp_s if i == 1 else se[j] for j, i in enumerate(free)}  # dTp = Tp dlogTp
    y_hat = y_all + best.fun
    return PmFit(model, stderr, rmse(y_hat, y_all), fit_percent(y_hat, y_all), at_bounds)


def _stderr(jac: np.ndarray, res: np.ndarray, p: int) -> list[float]:
    n = len(res)
    s2 = float(res @ res) / max(n - p, 1)
    try:
        cov = np.linalg.inv(jac.T @ jac) * s2
        return [float(math.sqrt(max(v, 0.0))) for v in np.diag(cov)]
    except np.linalg.LinAlgError:
        return [float("inf")] * p


def fit_static(data: Sequence[tuple[np.ndarray, np.ndarray]], fit_bias: bool = True) -> PmFit:
    """y = K u + bias by least squares (fit_bias False: through the origin, y = K u)."""
    u = np.concatenate([np.asarray(a, float) for a, _ in data])
    y = np.concatenate([np.asarray(b, float) for _, b in data])
    a = np.column_stack([u, np.ones_like(u)]) if fit_bias else u[:, None]
    th, *_ = np.linalg.lstsq(a, y, rcond=None)
    model = StaticGain(float(th[0]), float(th[1]) if fit_bias else 0.0)
    res = a @ th - y
    se = _stderr(a, res, a.shape[1])
    return PmFit(model, dict(zip(("k", "bias"), se)), rmse(a @ th, y), fit_percent(a @ th, y))


# ------------------------------------------------------------------ ARX baseline


@dataclass(frozen=True)
class ArxFit:
    model: Arx
    rmse: float
    fit_pct: float


def fit_arx(data: Sequence[tuple[np.ndarray, np.ndarray]], dt_s: float, max_delay_s: float = 0.4) -> ArxFit:
    """ARX(2,1) with the delay (whole samples) that gives the best free-run fit."""
    us = [np.asarray(u, float) for u, _ in data]
    ys = [np.asarray(y, float) for _, y in data]
    y_all = np.concatenate(ys)
    best = None
    for nk in range(1, max(1, int(round(max_delay_s / dt_s))) + 1):
        m = Arx.fit(us, ys, nk, dt_s)
        if abs(m.a2) >= 1 or abs(m.a1) >= 1 + m.a2:  # unstable: free run would diverge
            continue
        y_hat = np.concatenate([m.simulate(u, y[0], y[1]) for u, y in zip(us, ys)])
        e = rmse(y_hat, y_all)
        if best is None or e < best.rmse:
            best = ArxFit(m, e, fit_percent(y_hat, y_all))
    if best is None:
        raise ValueError("no stable ARX(2,1) model for any delay")
    return best


# ------------------------------------------------------------------ GP-NARX


@dataclass(frozen=True)
class GpFit:
    model: Any  # models.narx.NarxModel
    dt_s: float
    n_train: int
    rmse: float  # free-run on the identification data
    fit_pct: float


def fit_gp(data: Sequence[tuple[np.ndarray, np.ndarray]], dt_s: float, lags: int = 2, delay_s: float = 0.0,
           decimate: int = 1, n_max: int = 1000, hyper_subset: int | None = 400,
           sparse_inducing: int | None = None, restarts: int = 2,
           rng: np.random.Generator | None = None, mean: str = "zero",
           odd_about: Sequence[float] | None = None, pm: Fopdt | StaticGain | None = None) -> GpFit:
    """GP-NARX by maximum marginal likelihood (models.gp / models.narx).

    The NARX runs at dt_s * decimate. Why decimate: at 100 Hz successive attitude samples
    differ by less than their noise, so y(t-1) and y(t-2) nearly coincide and an axis-aligned
    (ARD) squared-exponential kernel cannot resolve the direction y(t-1) - y(t-2) that
    carries the dynamics; free-run simulation then drifts. At 25 Hz the lags are distinct.
    `delay_s` (the process model's dead time) shifts the input regressors by whole samples:
    with L = 2 and a dead time of several samples, u(t-1), u(t-2) would carry no information
    about y(t). Above n_max rows the exact GP trains on rows thinned evenly in time, and
    its hyperparameters are searched on a random `hyper_subset` of those; with
    sparse_inducing every row goes to a sparse GP with that many inducing points.

    mean (GP_MEANS): the GP's prior mean. "zero": the plain GP-NARX (the thesis's); "arx":
    a linear mean by one-step least squares; "pm": the process model `pm` (FOPDT or static
    gain, fitted by free run, so its gain and trim are right; models.narx.process_mean) as
    the mean, the GP on what it misses, so far from the data and at rest the model is the
    process model rather than drifting to the GP's constant prior. odd_about
    (models.narx) fits the map odd about that trim.
    """
    from models.gp import ExactGP, SparseGP
    from models.narx import NarxModel

    rng = rng if rng is not None else np.random.default_rng(0)
    ts = dt_s * decimate
    delay = int(math.floor(delay_s / ts + 1e-9))
    us = [np.asarray(u, float)[::decimate] for u, _ in data]
    ys = [np.asarray(y, float)[::decimate] for _, y in data]
    keep = [i for i, y in enumerate(ys) if len(y) > lags + delay + 1]
    if not keep:
        raise ValueError("GP fit: records too short for the regressors")
    if mean == "pm":
        from models.narx import process_mean

        if pm is None:
            raise ValueError("GP fit: mean 'pm' needs the process model")
        linear_mean: bool | np.ndarray = process_mean(pm, ts, lags, delay)
    elif mean in ("zero", "arx"):
        linear_mean = mean == "arx"
    else:
        raise ValueError(f"GP fit: mean must be one of {GP_MEANS}, got {mean!r}")
    if sparse_inducing:  # every row, M inducing inputs (M >= rows: exactly the exact GP)
        narx = NarxModel(SparseGP(sparse_inducing, "vfe"), lags, delay, linear_mean, odd_about)
        narx.fit([us[i] for i in keep], [ys[i] for i in keep], restarts=restarts, rng=rng)
    else:
        narx = NarxModel(ExactGP(), lags, delay, linear_mean, odd_about)
        narx.fit([us[i] for i in keep], [ys[i] for i in keep], n_max=n_max, restarts=restarts, rng=rng,
                 hyper_subset=hyper_subset)
    y_hat = np.concatenate([simulate_gp(narx, u, y) for u, y in zip(us, ys)])
    y_all = np.concatenate(ys)
    return GpFit(narx, ts, narx.n_train, rmse(y_hat, y_all), fit_percent(y_hat, y_all))


def simulate_gp(narx: Any, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Free-run at the NARX's own rate from the first lags + delay measured outputs."""
    return np.asarray(narx.simulate(u, y[: narx.start]), float)


def simulate_subsystem(sub: Any, use: str, u: np.ndarray, y: np.ndarray, dt_s: float) -> np.ndarray:
    """Free-run of one hybrid subsystem exactly as the vehicle flies it (models.hybrid
    runners, any dt: a GP sampled slower than dt is interpolated), from y[0] at rest."""
    from dataclasses import replace

    from models.hybrid import make_runner

    run = make_runner(replace(sub, use=use))
    y0 = float(y[0])
    u0 = sub.pm.steady_input(y0) if sub.pm is not None else float(u[0])
    run.reset(y0, u0)
    out = np.empty(len(u))
    out[0] = y0
    for k in range(len(u) - 1):
        out[k + 1] = run.step(float(u[k]), dt_s)
    return out


# ------------------------------------------------------------------ the whole hybrid model


# What the thesis's final simulator flies: process models for attitude, a GP for thrust.
THESIS_HYBRID = {"roll": "pm", "pitch": "pm", "yaw_rate": "pm", "thrust": "gp"}


# The grid rate FitOptions.gp_candidates are decimations of: the thesis's lags were chosen at
# these sample times, which describe the loops, not the log's rate
GP_CANDIDATES_REF_HZ = 100.0


@dataclass(frozen=True)
class FitOptions:
    methods: dict[str, str] = field(default_factory=lambda: {s: "both" for s in SUBSYSTEMS})  # pm|gp|both|none
    # pm | gp | auto (the lower free-run RMSE); THESIS_HYBRID is the thesis's choice
    fly: dict[str, str] = field(default_factory=lambda: {s: "auto" for s in SUBSYSTEMS})
    thrust_pm: str = "static"  # static (thesis) or fopdt
    mass_kg: float | None = None  # default: the flights' meta mass_kg, else 1 kg
    lags: int = 2
    gp_n_max: int = 1000
    gp_hyper_subset: int | None = 400
    # GP-NARX sample-rate candidates, chosen per subsystem by free-run RMSE on the last
    # `gp_holdout` of each identification record (see select_gp). They are decimations of a
    # GP_CANDIDATES_REF_HZ grid: at another grid rate they keep their sample times (0.02, 0.04,
    # 0.08 s; at 500 Hz decimations 10, 20, 40), never finer than the grid;
    # every candidate uses `lags` (the thesis's L = 2). Letting the hold-out also pick L = 1
    # (tried) helped the noise-free yaw-rate GP but leaves the thesis's model structure.
    gp_candidates: dict[str, tuple[int, ...]] = field(default_factory=lambda: {
        "roll": (2, 4, 8), "pitch": (2, 4, 8), "yaw_rate": (2, 4, 8), "thrust": (1, 2, 4)})
    gp_holdout: float = 0.25
    # The GP's prior means (fit_gp) tried with every candidate; select_gp keeps the best on
    # held-out data. Measured with tools/ident_report.py over seeds 0-3: "pm" (the process
    # model, FOPDT or static gain, as the mean) with gp_odd takes the all-GP Table II from
    # ax 0.20 / 0.19 m/s² (noise-free / noisy mean; max 0.31) to 0.050 / 0.081 (max 0.094)
    # and the real PX4 GP yaw-rate RMSE from 0.31 to 0.096 rad/s; letting the hold-out
    # choose between "zero" and "pm" (--gp-mean auto) picked "zero" where it then validated
    # worse (seed 0 noise-free all-GP ax 0.19); "arx" cost noise-free roll GP 90.7 -> 76.6 %.
    gp_means: tuple[str, ...] = ("pm",)
    # Subsystems whose GP-NARX is fitted odd about the trim (u = 0, y = the process model's
    # zero-input output): see models.narx. Attitude and yaw-rate loops of a symmetric
    # vehicle are; thrust (0..1 -> N) is not.
    gp_odd: tuple[str, ...] = ("roll", "pitch", "yaw_rate")
    gp_sparse_inducing: int | None = None
    gp_restarts: int = 2
    max_delay_s: float = 0.4
    seed: int = 0
    tilt_max_rad: float = math.radians(45.0)  # the flown model's reference clamps
    yaw_rate_max_rad_s: float = math.radians(200.0)
    # where a subsystem the data cannot support comes from (base_subsystem): BUNDLED_BASE
    # (models/data/hybrid_default.yaml), a model path, a HybridVehicle, or None (PASS_THROUGH)
    base: Any = "bundled"


@dataclass
class FitSummary:
    """What fitting found, per subsystem and method (identification data, free run), the
    subsystems taken from elsewhere, and the verdicts a user must see."""

    rows: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    # subsystem -> {"reason": why not fitted, "source": what the model flies instead}
    kept: dict[str, dict[str, str]] = field(default_factory=dict)
    # ground.quality.Verdict findings (data quality, parameters at bounds, trivial predictors):
    # fit prints them and puts them in --json; an "error" one makes fit refuse
    verdicts: list = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return self.rows

    def full_json(self) -> dict[str, Any]:
        return {"subsystems": self.rows, "kept_from_base": self.kept, "verdicts": [v.to_json() for v in self.verdicts]}

    def text(self) -> str:
        """Per subsystem: what flies and the held-out free-run RMSE of every method beside
        the trivial predictors; the subsystems kept from elsewhere; the flagged results."""
        cols = ("pm", "gp", "reference", "mean")
        lines = ["fit summary - held-out free-run RMSE (same block for every method)",
                 f"{'subsystem':<10}{'flies':>7}" + "".join(f"{c:>12}" for c in cols)]
        for sub in SUBSYSTEMS:
            if sub in self.rows:
                r = self.rows[sub]
                sc = r.get("holdout", {}).get("scores", {})
                cells = "".join(f"{sc[c]['rmse']:>12.4g}" if c in sc else f"{'-':>12}" for c in cols)
                lines.append(f"{sub:<10}{r.get('flies', '?'):>7}{cells}  {UNIT[sub]}")
            if sub in self.kept:
                k = self.kept[sub]
                lines.append(f"{sub:<10}{'kept':>7}  {k['reason']}; from {k['source']}")
        lines += [f"FLAGGED {v.code}: {v.message}" for v in self.verdicts if v.level != "info"]
        return "\n".join(lines)


def json_safe(x: Any) -> Any:
    """x with every non-finite float as None (strict JSON has no Infinity: a parameter at a
    bound has an infinite standard error, a diverged free run an infinite RMSE)."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def flights_for(flights: Sequence[Uniform], sub: str) -> list[Uniform]:
    """The flights tagged for this subsystem (meta 'subsystems'), else all of them."""
    tagged = [f for f in flights if sub in (f.meta.get("subsystems") or [])]
    return tagged or list(flights)


def trivial_predictions(sub: str, u: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    """The predictors a fitted subsystem must beat on the same data: output = reference
    (attitude and yaw rate, where command and response share a unit; not thrust, whose
    command is a fraction and response newtons) and output = the data's mean."""
    out = {"reference": np.asarray(u, float)} if UNIT[sub] != "N" else {}
    out["mean"] = np.full(len(y), float(np.mean(y)))
    return out


def score(y_hat: np.ndarray, y: np.ndarray) -> dict[str, float]:
    return {"rmse": rmse(y_hat, y), "fit_pct": fit_percent(y_hat, y)}


def holdout_split(data, fraction: float, min_len: int, groups: int = 4) -> tuple[list, list]:
    """(training part, held-out part) of records: each record is cut into `groups` equal
    stretches and the last `fraction` of every stretch is held out, so the held-out data
    sample the whole flight (early and late, calm and aggressive), not only its end. A
    record too short for pieces of min_len samples is held out whole at its end, or kept
    whole for training."""
    fit_part, hold_part = [], []
    for u, y in data:
        n = len(y)
        g = max(1, min(groups, int(n * fraction) // max(min_len, 1)))
        edges = [int(round(i * n / g)) for i in range(g + 1)]
        for a, b in zip(edges[:-1], edges[1:]):
            k = a + int((b - a) * (1.0 - fraction))
            if k - a >= min_len and b - k >= min_len:
                fit_part.append((u[a:k], y[a:k]))
                hold_part.append((u[k:b], y[k:b]))
            else:
                fit_part.append((u[a:b], y[a:b]))
    return fit_part, hold_part


# Subsystem a model flies when the data cannot support it and no base model is given:
# attitude and yaw rate follow their reference exactly (output = reference, a static gain
# of 1), thrust is a static gain through zero that hovers where the flights show the vehicle
# hovering (m g / that command at full command), or at half command when they show nothing.
PASS_THROUGH = ("pass-through (attitude/yaw rate = reference; thrust = m g / hover x command, hovering at the "
                "flown command, or at 0.5 when the flights show none)")
BUNDLED_BASE = "bundled"  # FitOptions.base: models/data/hybrid_default.yaml


def pass_through(sub: str, mass_kg: float, g: float, hover_at: float | None = None):
    from models.hybrid import Subsystem

    if sub != "thrust":
        return Subsystem("pm", StaticGain(1.0, 0.0))
    hover = hover_at if hover_at is not None and 0.0 < hover_at < 1.0 else 0.5
    return Subsystem("pm", StaticGain(mass_kg * g / hover, 0.0))


def _base_vehicle(base: Any):
    """FitOptions.base -> (HybridVehicle | None, label)."""
    if base is None:
        return None, PASS_THROUGH
    if isinstance(base, str):
        from models.hybrid import HybridVehicle
        from models.loader import DATA_DIR, load_model

        path = DATA_DIR / "hybrid_default.yaml" if base == BUNDLED_BASE else base
        m = load_model(path)
        if not isinstance(m, HybridVehicle):
            raise ValueError(f"{path}: a base model must be kind: hybrid")
        return m, f"base model {path}"
    return base, f"base model {base.config.name}"


def base_subsystem(sub: str, base: Any, mass_kg: float, g: float, hover_at: float | None = None):
    """(Subsystem, source) for a subsystem the data cannot support: the base model's (its
    thrust map scaled by mass / base mass, so it hovers at the base's command, or, given
    hover_at, the command the data show the vehicle hovering at: the base's shape with its
    command axis stretched onto that hover), else the documented pass-through."""
    from models.hybrid import Subsystem

    vehicle, label = _base_vehicle(base)
    if vehicle is None:
        return pass_through(sub, mass_kg, g, hover_at), PASS_THROUGH
    s = vehicle.config.subsystem(sub)
    if sub != "thrust":
        return s, label
    r = mass_kg / vehicle.config.mass_kg
    if s.pm is None:
        return (pass_through(sub, mass_kg, g, hover_at),
                PASS_THROUGH + f" ({label} has no process-model thrust to scale)")
    pm = replace(s.pm, k=s.pm.k * r, bias=s.pm.bias * r)
    how = f"{label}, thrust x {r:.4g} (mass {mass_kg:g} / {vehicle.config.mass_kg:g} kg)"
    base_hover = pm.steady_input(mass_kg * g)
    if hover_at is not None and 0.0 < hover_at < 1.0 and 0.0 < base_hover:
        pm = replace(pm, k=pm.k * base_hover / hover_at)  # T(u) = T_base(u base_hover / hover_at)
        how += f", command x {base_hover / hover_at:.4g} (hover {base_hover:.3f} -> the flown {hover_at:.3f})"
    return Subsystem("pm", pm), how


def fit_hybrid(flights: Sequence[Uniform], opts: FitOptions | None = None,
               progress: Progress = no_progress, name: str = "hybrid", notes: str = ""):
    """Fit every subsystem; returns (HybridVehicle, FitSummary).

    Each fitted method is scored on the same held-out block (the last opts.gp_holdout of
    every record, at the flight's rate, as the vehicle flies it) next to the trivial
    predictors; `fly auto` picks the lower held-out RMSE among methods that beat both.
    A subsystem switched off (methods 'none'), without its signals, or with no method
    beating the trivial predictors is kept from opts.base (see base_subsystem). A thrust
    map that cannot hover falls back GP -> process model; if neither can, fit refuses.
    """
    from models.hybrid import HybridConfig, HybridVehicle, Subsystem, solve_hover, steady_thrust

    opts = opts or FitOptions()
    masses = {float(f.meta["mass_kg"]) for f in flights if "mass_kg" in f.meta}
    mass = opts.mass_kg if opts.mass_kg is not None else (masses.pop() if len(masses) == 1 else 1.0)
    flights = [derive_signals(f, mass) for f in flights]
    dts = [f.dt_s for f in flights]
    if not same_sample_time(dts):
        raise ValueError(f"flights have different sample times {sorted(set(dts))}; resample them to one rate")
    dt = dts[0]
    g_ms2 = GRAVITY
    summary = FitSummary()
    subs = {}
    thrust_noise_n = 0.0
    thrust_range = (0.0, 1.0)
    thrust_u = None  # the identification data's thrust commands (the hover they flew at)

    def keep_from_base(sub: str, reason: str) -> None:
        # a thrust kept from the base still hovers where this vehicle flew, if the data show it
        at = flown_hover(thrust_u)[0] if sub == "thrust" and thrust_u is not None else None
        s, source = base_subsystem(sub, opts.base, mass, g_ms2, at)
        subs[sub] = s
        summary.kept[sub] = {"reason": reason, "source": source}
        progress(f"  {sub}: {reason}; the model keeps {source}")

    for sub in SUBSYSTEMS:
        method = opts.methods.get(sub, "both")
        if method == "none":
            keep_from_base(sub, f"not fitted ({sub} none)")
            continue
        try:
            data = subsystem_io(flights_for(flights, sub), sub)
        except MissingSignals as e:
            keep_from_base(sub, f"skipped: {e}")
            continue
        n = sum(len(y) for _, y in data)
        row: dict[str, dict[str, Any]] = {}
        if sub == "thrust":
            thrust_u = np.concatenate([u for u, _ in data])
        progress(f"fit {sub}: {len(data)} record(s), {n} samples at {1 / dt:g} Hz")
        fit_pm = fit_static if sub == "thrust" and opts.thrust_pm == "static" else \
            (lambda d: fit_fopdt(d, dt, opts.max_delay_s))
        # every method is trained on the first part of each record and scored on the same
        # held-out last part (like with like, at the flight's rate, as the vehicle flies it);
        # the models are kept as trained: a refit on all the data would be an unscored model
        fit_part, hold_part = holdout_split(data, opts.gp_holdout, max(10, 4 * (opts.lags + 2)))
        hold = hold_part or data  # records too short to split: trained and scored on all (noted)
        try:
            # the process model is always fitted: it gives the dead time the GP's regressors need
            pm = fit_pm(fit_part if hold_part else data)
        except ValueError as e:
            keep_from_base(sub, f"skipped: {e}")
            continue
        free_pm, flat = pm, None
        if sub == "thrust" and not slope_is_shown(pm):
            b, se_b = zero_command_thrust(pm)
            raise ValueError(f"thrust: the identified thrust map cannot hover: thrust at zero command is {b:.3g} N "
                             f"against the weight {mass * g_ms2:.3g} N and the data show no thrust response to "
                             f"the command (K {pm.model.k:.3g} ± {pm.stderr.get('k', math.inf):.2g} N/unit; on the "
                             "ground or a bench?); --thrust none keeps the base model's thrust")
        if sub == "thrust":  # a free map flatter than rotor thrust allows is refitted through zero
            fit_origin = (lambda d: fit_static(d, fit_bias=False)) if opts.thrust_pm == "static" else \
                (lambda d: fit_fopdt(d, dt, opts.max_delay_s, fit_bias=False))
            pm, flat = physical_thrust_map(pm, fit_origin, fit_part if hold_part else data, mass * g_ms2)
            if flat is not None:
                summary.verdicts.append(flat)
                progress(f"  {flat.message}")
        row["pm"] = {"params": pm.model.to_dict(), "stderr": pm.stderr, "rmse": pm.rmse, "fit_pct": pm.fit_pct,
                     "at_bounds": pm.at_bounds}
        if flat is not None:
            row["pm"]["free_fit"] = {"params": free_pm.model.to_dict(), "stderr": free_pm.stderr}
        progress(f"  pm  {_describe(pm.model, pm.stderr)}  free-run RMSE {pm.rmse:.4g} {UNIT[sub]}")
        for p_name, where in pm.at_bounds.items():
            summary.verdicts.append(Verdict("warning", "parameter_at_bound",
                                            f"{sub}: process-model parameter {p_name} at its {where} bound "
                                            "(not determined by the data)"))
        arx = fit_arx(data, dt, opts.max_delay_s)
        row["arx"] = {"nk": arx.model.nk, "rmse": arx.rmse, "fit_pct": arx.fit_pct}
        y_hold = np.concatenate([y for _, y in hold])
        held: dict[str, dict[str, float]] = {}
        preds = {"pm": np.concatenate([simulate_pm(pm.model, u, y, dt) for u, y in hold])}
        held["pm"] = score(preds["pm"], y_hold)
        gp, gp_dt = None, dt
        gp_flat = False
        if method in ("gp", "both"):
            td = pm.model.td_s if isinstance(pm.model, Fopdt) else 0.0
            # one stream per subsystem: a subsystem's GP does not change with which others are fitted
            rng = np.random.default_rng([opts.seed, SUBSYSTEMS.index(sub)])
            odd = (pm.model.bias, 0.0) if sub in opts.gp_odd else None
            decs = (max(1, round(d / (GP_CANDIDATES_REF_HZ * dt))) for d in opts.gp_candidates.get(sub, (1,)))
            candidates = tuple((dec, opts.lags) for dec in dict.fromkeys(decs))
            g, g_mean, scores = select_gp(data, dt, td, candidates, opts, rng, progress, odd, pm.model,
                                          split=(fit_part, hold_part))
            gp, gp_dt = g.model, g.dt_s
            row["gp"] = {"n_train": g.n_train, "rmse": g.rmse, "fit_pct": g.fit_pct, "delay": g.model.delay,
                         "sample_time_s": g.dt_s, "lags": g.model.lags, "mean": g_mean,
                         "odd_about": g.model.odd_about, "holdout_rmse": scores}
            gsub = Subsystem("gp", None, g.model, g.dt_s)
            preds["gp"] = yh = np.concatenate([simulate_subsystem(gsub, "gp", u, y, dt) for u, y in hold])
            held["gp"] = score(yh, y_hold) if np.all(np.isfinite(yh)) else {"rmse": math.inf, "fit_pct": -math.inf}
            progress(f"  gp  N={g.n_train}  free-run RMSE {g.rmse:.4g} {UNIT[sub]}")
            if sub == "thrust":
                se_b = zero_command_thrust(free_pm)[1]
                allowed = IDLE_SIGMAS * se_b if math.isfinite(se_b) else 0.0
                u_fit = np.concatenate([u for u, _ in data])
                idle = gp_zero_command_thrust(lambda v: steady_thrust(gsub, v, mass * g_ms2), u_fit)
                if not idle <= allowed:  # the same test as the free process model's (ground.thrust_map)
                    gp_flat = True
                    summary.verdicts.append(Verdict(
                        "warning", "gp_thrust_flat", f"thrust: the GP's steady map over the flown commands meets "
                        f"zero command at {idle:.3g} N ({100 * idle / (mass * g_ms2):.0f} % of the weight; allowed "
                        f"{allowed:.2g} N): flatter than rotor thrust, not flown"))
                    progress(f"  {summary.verdicts[-1].message}")
        for t_name, p in _trivial_pooled(sub, hold).items():
            held[t_name] = score(p, y_hold)
        floor = min(held[t]["rmse"] for t in ("reference", "mean") if t in held)
        beats = {m: held[m]["rmse"] < floor for m in ("pm", "gp") if m in held}
        row["holdout"] = {"block": f"last {opts.gp_holdout:g} of each record" if hold_part else
                          "all data (records too short to hold out)", "n": int(len(y_hold)), "scores": held,
                          "beats_trivial": beats}
        progress("  held-out free-run RMSE: " + ", ".join(f"{m} {v['rmse']:.4g}" for m, v in held.items()))
        for m, ok in beats.items():
            if not ok:
                summary.verdicts.append(Verdict("warning", "no_better_than_trivial",
                                                f"{sub}: {m} does not beat the trivial predictors on held-out "
                                                f"data (RMSE {held[m]['rmse']:.4g} vs {floor:.4g} {UNIT[sub]})"))
        if "gp" in preds:
            d, se = mse_difference(preds["gp"], preds["pm"], y_hold)
            row["holdout"]["gp_minus_pm_mse"] = {"mean": d, "stderr": se}
        keep_pm = method in ("pm", "both")
        fly = opts.fly.get(sub, "auto")
        if fly == "auto":  # the better held-out free run among methods that beat the trivial ones
            ok = [m for m in ("pm", "gp") if beats.get(m) and (m == "gp" and not gp_flat or m == "pm" and keep_pm)]
            if not ok:
                row["flies"] = "base"
                summary.rows[sub] = row
                keep_from_base(sub, "no fitted method beats the trivial predictors on held-out data")
                continue
            fly = ok[0]
            if len(ok) == 2:
                d, se = row["holdout"]["gp_minus_pm_mse"].values()
                # the GP flies only where it is better beyond the score's own uncertainty
                # (~95 %); otherwise the process model, 4 parameters against a GP's hundreds
                fly = "gp" if d + 2.0 * se < 0.0 else "pm"
        if fly == "gp" and (gp is None or gp_flat):
            fly = "pm"
        if fly == "pm" and not keep_pm and not gp_flat:
            fly = "gp"
        row["flies"] = fly
        subs[sub] = Subsystem(fly, pm.model if keep_pm or fly == "pm" else None, gp, gp_dt, arx.model)
        summary.rows[sub] = row
        if sub == "thrust":
            u_all = np.concatenate([u for u, _ in data])
            thrust_range = (float(np.min(u_all)), float(np.max(u_all)))
            # the thrust map's own scatter: a hover closer than this to the command's ends
            # is within the map's noise of not existing
            thrust_noise_n = pm.rmse
    cfg = HybridConfig(**subs, mass_kg=mass, tilt_max_rad=opts.tilt_max_rad,
                       yaw_rate_max_rad_s=opts.yaw_rate_max_rad_s, name=name,
                       notes=_notes(notes, summary))
    weight = mass * cfg.gravity_m_s2
    hover, problem = solve_hover(cfg.thrust, weight, thrust_noise_n)
    if problem and cfg.thrust.use == "gp" and cfg.thrust.pm is not None:
        summary.verdicts.append(Verdict("warning", "gp_cannot_hover",
                                        f"thrust: GP cannot hover ({problem}); flying the process model"))
        progress(f"  thrust GP cannot hover ({problem}): flying the process model")
        cfg = replace(cfg, thrust=replace(cfg.thrust, use="pm"))
        summary.rows["thrust"]["flies"] = "pm"
        hover, problem = solve_hover(cfg.thrust, weight, thrust_noise_n)
    if not problem and thrust_u is not None and cfg.thrust.use == "gp" and cfg.thrust.pm is not None \
            and hover_verdict(hover, thrust_u, "the GP") is not None:
        v = hover_verdict(hover, thrust_u, "the GP")
        summary.verdicts.append(Verdict("warning", v.code, v.message + "; flying the process model"))
        progress(f"  {v.message}: flying the process model")
        cfg = replace(cfg, thrust=replace(cfg.thrust, use="pm"))
        summary.rows["thrust"]["flies"] = "pm"
        hover, problem = solve_hover(cfg.thrust, weight, thrust_noise_n)
    if not problem and thrust_u is not None and (v := hover_verdict(hover, thrust_u, "the model")) is not None:
        if "thrust" in summary.rows and opts.fly.get("thrust", "auto") == "auto":
            # auto: the base's thrust shape at the flown hover rather than a map hovering elsewhere
            summary.verdicts.append(v)
            summary.rows["thrust"]["flies"] = "base"
            keep_from_base("thrust", f"the fitted map {v.message.split(': ', 1)[1]}")
            cfg = replace(cfg, thrust=subs["thrust"])
            hover, problem = solve_hover(cfg.thrust, weight, thrust_noise_n)
        else:  # flown as asked, it would hover where the vehicle never did: fit refuses (--accept-flagged)
            summary.verdicts.append(Verdict("error", v.code, v.message))
            progress(f"  {v.message}")
    if problem:
        raise ValueError(f"thrust: the identified thrust map cannot hover: {problem} (mass {mass:g} kg; "
                         "a log with too little throttle variation, or a wrong --mass-kg)")
    if "thrust" in summary.rows and not thrust_range[0] <= hover <= thrust_range[1]:
        summary.verdicts.append(Verdict("warning", "hover_extrapolated",
                                        f"thrust: hover command {hover:.3f} lies outside the identification "
                                        f"data's commands {thrust_range[0]:.3f}..{thrust_range[1]:.3f} (extrapolated)"))
    cfg = replace(cfg, notes=_notes(notes, summary))
    return HybridVehicle(cfg), summary


def mse_difference(a: np.ndarray, b: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Mean of (a - y)^2 - (b - y)^2 and its standard error by batch means (free-run errors
    are correlated in time: contiguous batches, floor(sqrt(n)) of them, the usual choice)."""
    d = (np.asarray(a) - y) ** 2 - (np.asarray(b) - y) ** 2
    if not np.all(np.isfinite(d)):
        return (math.inf if not np.all(np.isfinite(a)) else -math.inf), 0.0
    n_b = max(2, int(math.sqrt(len(d))))
    size = len(d) // n_b
    if size < 1:
        return float(np.mean(d)), math.inf
    means = d[: n_b * size].reshape(n_b, size).mean(axis=1)
    return float(np.mean(d)), float(np.std(means, ddof=1) / math.sqrt(n_b))


def _trivial_pooled(sub: str, records) -> dict[str, np.ndarray]:
    """trivial_predictions over several records (the mean is the pooled mean)."""
    u = np.concatenate([u for u, _ in records])
    y = np.concatenate([y for _, y in records])
    return trivial_predictions(sub, u, y)


def _notes(notes: str, summary: FitSummary) -> str:
    extra = [f"{s}: {k['reason']}; kept {k['source']}." for s, k in summary.kept.items()]
    extra += [f"flagged: {v.message}." for v in summary.verdicts if v.level != "info"]
    return " ".join([notes, *extra]).strip()


def select_gp(data, dt: float, td_s: float, candidates, opts: FitOptions, rng: np.random.Generator,
              progress: Progress = no_progress, odd_about: Sequence[float] | None = None,
              pm: Fopdt | None = None, split: tuple[list, list] | None = None) -> tuple[GpFit, str, dict[str, float]]:
    """Pick the GP-NARX sample rate, lags and prior mean (opts.gp_means) by free-run RMSE
    on held-out data; returns (fit, mean, scores).

    One-step GP-NARX fits are fragile in free run (a map that predicts the next sample well
    can still drift when fed its own outputs), and which rate/lags work depends on the data:
    so each candidate is trained on the first part of every record and judged by free-run
    simulation, the way validation will judge it: on the held-out last part (time-series
    hold-out, never shuffled samples) and on its own training part, keeping the worse.
    """
    from models.hybrid import Subsystem

    if split is None:
        fit_part, hold_part = [], []
        for u, y in data:
            k = int(len(y) * (1.0 - opts.gp_holdout))
            fit_part.append((u[:k], y[:k]))
            hold_part.append((u[k:], y[k:]))
    else:
        fit_part, hold_part = split
    means = [m for m in opts.gp_means if m != "pm" or pm is not None] or ["zero"]
    trials = [(dec, lags, m) for dec, lags in candidates for m in means]
    # each trial draws from its own stream, so its GP does not depend on which others are tried
    base = int(rng.integers(2 ** 62))

    def stream(dec: int, lags: int, mean: str) -> np.random.Generator:
        return np.random.default_rng([base, dec, lags, GP_MEANS.index(mean)])

    scores: dict[str, float] = {}
    best = None
    # even a single candidate trains on the first part only: it is then scored on the same
    # held-out block as the process model (fit_hybrid's fly-auto choice)
    if hold_part:
        for dec, lags, mean in trials:
            try:
                g = fit_gp(fit_part, dt, lags, td_s, dec, opts.gp_n_max, opts.gp_hyper_subset,
                           opts.gp_sparse_inducing, opts.gp_restarts, stream(dec, lags, mean), mean, odd_about, pm)
            except ValueError:
                continue
            sub = Subsystem("gp", None, g.model, g.dt_s)
            # the worse of hold-out and training-part free runs: a candidate must neither
            # generalise badly nor diverge on the data it was trained on
            e = max(_free_run_rmse(sub, hold_part, dt), _free_run_rmse(sub, fit_part, dt))
            e = e if math.isfinite(e) else math.inf
            key = f"{1 / g.dt_s:g}Hz_L{lags}_{mean}"
            scores[key] = e
            progress(f"  gp  candidate {key}: free-run RMSE {e:.4g} (worse of hold-out, training part)")
            if best is None or e < best[0]:
                best = (e, g, mean)
    if best is not None:
        # kept as trained: a refit on all the data is a different (unvalidated) GP, and
        # GP-NARX free runs are sensitive enough to that to matter
        return best[1], best[2], scores
    dec, lags, mean = trials[0]
    g = fit_gp(data, dt, lags, td_s, dec, opts.gp_n_max, opts.gp_hyper_subset, opts.gp_sparse_inducing,
               opts.gp_restarts, stream(dec, lags, mean), mean, odd_about, pm)
    return g, mean, scores


def _free_run_rmse(sub: Any, records, dt: float) -> float:
    yh = np.concatenate([simulate_subsystem(sub, "gp", u, y, dt) for u, y in records])
    return rmse(yh, np.concatenate([y for _, y in records]))


def _describe(m: Fopdt | StaticGain, se: dict[str, float]) -> str:
    parts = []
    for k, v in m.to_dict().items():
        if k == "type":
            parts.append(str(v))
            continue
        parts.append(f"{k}={v:.4g}" + (f"±{se[k]:.2g}" if k in se else ""))
    return " ".join(parts)
