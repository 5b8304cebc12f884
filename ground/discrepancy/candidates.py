"""Fitting each candidate effect to the residual of a model on a flight.

Every effect's contribution is computed *around the model's own prediction*, so fitting is
least squares on arrays, with no re-simulation:
- force effects (drag, wind, attitude bias, ground effect): the effect's own hooks evaluated
  at the measured position, velocity and attitude and at the model's thrust; the change is
  (scale - 1) · thrust along the thrust axis + the extra acceleration. Linear in drag, wind;
  nearly so in the attitude bias; a 1-D search in the rotor radius.
- command-side effects on thrust (lag, curve, battery sag): the model's thrust response is
  close to linear and time-invariant in its command, and linear time-invariant operators
  commute, so lagging the command lags the thrust: the effect acts on the model's thrust
  expressed as a command. The lag uses a first-order-hold discretisation (the thrust is a
  continuous signal, sampled).
- delay: a time-invariant model's response to delayed commands is its response, delayed.
The selection re-simulates the winning effects for real before reporting any gain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
from scipy.optimize import least_squares

from ground.discrepancy.simulate import SCALE, FlightData, Prediction
from models import effects as E
from models import frames
from models.vehicle import GRAVITY_M_S2, PilotCommand

THRUST_FILTERS = (E.ThrustCurve, E.BatterySag)
# A typical-strength effect must change the signals by at least this much, as the root of the
# summed squares in SCALE units (a signal-to-noise ratio for unit noise), to be revealable.
SENSITIVITY_FLOOR = 6.0


@dataclass
class Context:
    """What every candidate needs from one flight and the current model's prediction on it."""

    data: FlightData
    pred: Prediction
    hover_thrust_norm: float
    idx: np.ndarray = field(default=None)  # samples used (valid ones)

    def __post_init__(self) -> None:
        if self.idx is None:
            self.idx = np.flatnonzero(self.pred.valid)
        d = self.data
        self.rot = frames.rot_from_euler_array(d.euler_rad)  # body -> NED per sample
        self.q = frames.quat_from_euler_array(d.euler_rad)


def _thrust_axis_delta(ctx: Context, d_thrust_acc: np.ndarray) -> np.ndarray:
    """(n, 6) change from extra collective thrust acceleration (along -z body)."""
    out = np.zeros((len(ctx.data), 6))
    out[:, 3:6] = -ctx.rot[:, :, 2] * d_thrust_acc[:, None]
    return out


def _lag_foh(u: np.ndarray, seg: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """First-order lag of a sampled continuous signal (first-order-hold exact)."""
    a = math.exp(-dt / tau)
    b0 = 1.0 - tau / dt * (1.0 - a)
    b1 = tau / dt * (1.0 - a) - a
    y = np.empty_like(u)
    for k in range(u.size):
        if k == 0 or seg[k] != seg[k - 1]:
            y[k] = u[k]
        else:
            y[k] = a * y[k - 1] + b0 * u[k] + b1 * u[k - 1]
    return y


def delta(effect: E.Effect, ctx: Context) -> np.ndarray:
    """(len(idx), 6): how adding `effect` changes the model's predicted SIGNALS."""
    d, p = ctx.data, ctx.pred
    idx = ctx.idx
    if effect.has_force:
        out = np.zeros((idx.size, 6))
        pos = np.nan_to_num(d.pos_ned_m, nan=-1e3)
        pos = pos - np.array([0.0, 0.0, d.ground_z_ned_m])
        vel = np.nan_to_num(d.vel_ned_m_s)
        for j, k in enumerate(idx):
            q = tuple(ctx.q[k])
            a_t = float(p.thrust_acc_m_s2[k])
            c = E.EffectContext(tuple(pos[k]), tuple(vel[k]), q, a_t)
            scale, acc = E.apply_forces((effect,), c)
            r = ctx.rot[k]
            out[j, 3:6] = acc
            if scale != 1.0:
                out[j, 3:6] += -r[:, 2] * (scale - 1.0) * a_t
        return out
    g = GRAVITY_M_S2
    uh = ctx.hover_thrust_norm
    u_model = p.thrust_acc_m_s2 * uh / g  # the model's thrust, as the command that holds it
    if isinstance(effect, E.ThrustLag):
        if effect.tau_s <= 0.0:
            return np.zeros((idx.size, 6))
        du = _lag_foh(u_model, d.seg, d.dt_s, effect.tau_s) - u_model
        return _thrust_axis_delta(ctx, du * g / uh)[idx]
    if isinstance(effect, THRUST_FILTERS):
        f = effect.make_filter()
        du = np.zeros(len(d))
        if f is not None:
            dt = d.dt_s
            for k in range(len(d)):  # one run over every segment: battery use carries over gaps
                du[k] = f.apply(PilotCommand(thrust_norm=float(u_model[k])), dt).thrust_norm - u_model[k]
        return _thrust_axis_delta(ctx, du * g / uh)[idx]
    if isinstance(effect, E.CommandDelay):
        # the model's own outputs, delayed; its acceleration is delayed in its own heading and
        # then turned to the measured heading now, as simulate() does
        out = np.zeros((len(d), 6))
        own = np.column_stack([p.out[:, :3], p.acc_model_ned_m_s2, p.yaw_model_rad])
        for s in np.unique(d.seg):
            m = np.flatnonzero(d.seg == s)
            t = d.t_s[m]
            tq = np.maximum(t - effect.delay_s, t[0])
            own_m = own[m].copy()
            own_m[:, 6] = np.unwrap(own_m[:, 6])  # heading is interpolated, so never across ±π
            late = np.column_stack([np.interp(tq, t, own_m[:, j]) for j in range(7)])
            out[m, :3] = late[:, :3]
            turn = d.euler_rad[m, 2] - late[:, 6]
            c, sn = np.cos(turn), np.sin(turn)
            out[m, 3] = c * late[:, 3] - sn * late[:, 4]
            out[m, 4] = sn * late[:, 3] + c * late[:, 4]
            out[m, 5] = late[:, 5]
        return (out - p.out)[idx]
    raise TypeError(f"no linearisation for effect {effect.NAME}")


# ------------------------------------------------------------------ fitting


@dataclass
class CandidateFit:
    name: str
    effect: E.Effect | None
    params: dict[str, float]
    stderr: dict[str, float]
    sse_before: float  # normalised SSE on the fitting flight (valid samples)
    sse_after: float
    n: int
    k: int  # number of fitted parameters
    identifiable: bool = True
    reason: str = ""  # why not identifiable, or notes
    at_bound: tuple[str, ...] = ()

    @property
    def gain(self) -> float:
        return 1.0 - self.sse_after / self.sse_before if self.sse_before > 0 else 0.0


def free_params(cls: type[E.Effect]) -> list[str]:
    return [f.name for f in fields(cls) if f.name not in cls.FIXED]


def _build(cls, names, x, base: dict[str, float] | None = None) -> E.Effect:
    kw = dict(base or {})
    kw.update({n: float(v) for n, v in zip(names, x)})
    return cls(**kw)


def _grid(spec: E.ParamSpec, n: int = 12) -> np.ndarray:
    lo, hi = spec.lo, spec.hi
    if lo > 0 and hi / lo > 20:
        return np.geomspace(lo, hi, n)
    return np.linspace(lo, hi, n)


# Effects whose residual is nonlinear in a single parameter: search a grid first.
GRID_SEARCH = ("ground_effect", "thrust_lag", "delay")


def excitation_problem(cls: type[E.Effect], ctx: Context) -> str:
    """Why this flight cannot reveal the effect ('' when it can), from the regimes flown."""
    d = ctx.data
    idx = ctx.idx
    if cls in (E.LinearDrag, E.QuadraticDrag):
        if not d.has_velocity:
            return "the log has no velocity"
        speed = np.linalg.norm(d.vel_ned_m_s[idx], axis=1)
        p90 = float(np.percentile(speed, 90))
        if p90 < 1.0:
            return f"the flight never moves fast enough (90th percentile speed {p90:.2f} m/s < 1 m/s)"
    if cls is E.GroundEffect:
        if not d.has_height:
            return "the log has no height"
        low = float(np.mean(d.height_m[idx] < 0.6)) * len(idx) * d.dt_s
        if low < 1.0:
            return (f"the flight spends {low:.1f} s below 0.6 m above the ground (needs >= 1 s)"
                    + ("" if d.ground_known else "; ground height assumed at the lowest point flown"))
    if cls in (E.AttitudeBias, E.Wind):
        yaw = d.euler_rad[idx, 2]
        resultant = float(abs(np.mean(np.exp(1j * yaw))))
        if resultant > 0.9:
            return ("yaw stays within a narrow range, so a body-fixed thrust tilt (attitude bias) and a "
                    "world-fixed push (wind) look the same")
    if cls is E.BatterySag:
        used = float(np.sum(np.clip(d.cmd[:, 3], 0, 1)) * d.dt_s)
        if used < 5.0:
            return f"the flight is too short to drain the battery ({used:.1f} full-throttle s < 5)"
    if cls is E.ThrustCurve:
        u = d.cmd[idx, 3]
        spread = float(np.percentile(u, 95) - np.percentile(u, 5))
        if spread < 0.08:
            return f"the thrust command barely varies (5-95 % spread {spread:.3f} < 0.08)"
    typical = cls(**cls.TYPICAL) if cls.TYPICAL else None
    if typical is not None:
        s = float(np.sqrt(np.sum((delta(typical, ctx) / SCALE) ** 2)))
        if s < SENSITIVITY_FLOOR:
            return (f"a typical {cls.NAME} ({', '.join(f'{k}={v:g}' for k, v in cls.TYPICAL.items())}) would leave "
                    f"a signal-to-noise ratio of only {s:.1f} (< {SENSITIVITY_FLOOR:g}) on this flight")
    return ""


def effective_n(r_norm: np.ndarray) -> float:
    """Samples' worth of independent information: n (1 - ρ)/(1 + ρ), ρ the lag-1 correlation."""
    n = r_norm.shape[0]
    rho = []
    for j in range(r_norm.shape[1]):
        x = r_norm[:, j] - r_norm[:, j].mean()
        v = float(x @ x)
        if v > 0:
            rho.append(float(x[1:] @ x[:-1]) / v)
    rho_m = min(max(float(np.mean(rho)) if rho else 0.0, 0.0), 0.995)
    return max(2.0, n * (1.0 - rho_m) / (1.0 + rho_m))


def fit(cls: type[E.Effect], ctx: Context, resid: np.ndarray, check_excitation: bool = True) -> CandidateFit:
    """Least-squares fit of one effect to `resid` ((n, 6), all samples) on ctx.idx."""
    r = resid[ctx.idx] / SCALE
    sse0 = float(np.sum(r * r))
    names = free_params(cls)
    if check_excitation:
        why = excitation_problem(cls, ctx)
        if why:
            return CandidateFit(cls.NAME, None, {}, {}, sse0, sse0, r.shape[0], len(names), False, why)
    fixed = {f.name: f.default for f in fields(cls) if f.name in cls.FIXED}
    specs = [cls.PARAMS[n] for n in names]
    lo = np.array([s.lo for s in specs])
    hi = np.array([s.hi for s in specs])

    def res(x):
        return ((r - delta(_build(cls, names, x, fixed), ctx) / SCALE)).ravel()

    interior = lambda x: np.clip(x, lo + 1e-3 * (hi - lo), hi - 1e-3 * (hi - lo))  # noqa: E731
    if cls.NAME in GRID_SEARCH:
        grid = _grid(specs[0], 14)
        costs = [float(np.sum(res([g]) ** 2)) for g in grid]
        starts = [np.array([grid[int(np.argmin(costs))]])]
    else:  # from nothing and from a typical strength: keep the better (trf can stall at a bound)
        starts = [np.zeros(len(names)), np.array([cls.TYPICAL.get(n, 0.0) for n in names])]
    sol = None
    for x0 in starts:
        s_ = least_squares(res, interior(x0), bounds=(lo, hi), x_scale=np.maximum(hi - lo, 1e-9) * 0.1,
                           diff_step=1e-4, max_nfev=80)
        if sol is None or s_.cost < sol.cost:
            sol = s_
    x = sol.x
    sse1 = float(np.sum(sol.fun ** 2))
    m = r.size
    n_eff_scale = r.shape[0] / effective_n(sol.fun.reshape(r.shape))
    stderr = {}
    try:
        jac = sol.jac
        cov = np.linalg.pinv(jac.T @ jac) * sse1 / max(m - len(x), 1) * n_eff_scale
        stderr = {nm: float(math.sqrt(max(cov[i, i], 0.0))) for i, nm in enumerate(names)}
    except np.linalg.LinAlgError:  # pragma: no cover - degenerate Jacobian
        stderr = {nm: float("inf") for nm in names}
    span = hi - lo
    at_bound = tuple(nm for i, nm in enumerate(names)
                     if (x[i] - lo[i] < 1e-3 * span[i] and lo[i] != 0.0) or hi[i] - x[i] < 1e-3 * span[i])
    eff = _build(cls, names, x, fixed)
    return CandidateFit(cls.NAME, eff, eff.params(), stderr, sse0, sse1, r.shape[0], len(names), True, "", at_bound)


def joint_refit(effects: list[E.Effect], ctx: Context, resid: np.ndarray,
                keep: tuple[type[E.Effect], ...] = ()) -> list[E.Effect]:
    """Refit several effects together, their changes superposed around the same prediction.

    Greedy selection fits each effect given the ones before it; one fitted while a later
    one was still missing absorbs part of it. A joint refit after each addition removes that
    bias. Effects of a type in `keep` stay as they are (their parameter came from a
    re-simulation search the linearisation cannot improve on)."""
    r = resid[ctx.idx] / SCALE
    free = [(i, n) for i, e in enumerate(effects) if not isinstance(e, keep) for n in free_params(type(e))]
    if not free:
        return list(effects)
    fixed_delta = sum((delta(e, ctx) for e in effects if isinstance(e, keep)), np.zeros_like(r)) / SCALE
    lo = np.array([type(effects[i]).PARAMS[n].lo for i, n in free])
    hi = np.array([type(effects[i]).PARAMS[n].hi for i, n in free])

    def build(x):
        out = list(effects)
        for (i, n), v in zip(free, x):
            out[i] = type(out[i])(**{**out[i].params(), n: float(v)})
        return out

    def res(x):
        tot = fixed_delta.copy()
        for e in build(x):
            if not isinstance(e, keep):
                tot += delta(e, ctx) / SCALE
        return (r - tot).ravel()

    x0 = np.clip([effects[i].params()[n] for i, n in free], lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo))
    sol = least_squares(res, x0, bounds=(lo, hi), x_scale=np.maximum(hi - lo, 1e-9) * 0.1, diff_step=1e-4,
                        max_nfev=60)
    return build(sol.x)
