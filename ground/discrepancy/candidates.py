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

from ground.discrepancy.simulate import SCALE, FlightData, Prediction, thrust_axis_swap
from models import effects as E
from models import frames
from models.vehicle import GRAVITY_M_S2, PilotCommand

THRUST_FILTERS = (E.ThrustCurve, E.BatterySag)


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
        self._force_points: list | None = None

    def force_points(self) -> list:
        """Per used sample: the effect context, the model's thrust acceleration and the body z
        axis in NED. Built once: a force effect's fit evaluates it ~60 times per parameter set."""
        if self._force_points is None:
            d, p = self.data, self.pred
            pos = np.nan_to_num(d.pos_ned_m, nan=-1e3) - np.array([0.0, 0.0, d.ground_z_ned_m])
            pos, vel = pos[self.idx].tolist(), np.nan_to_num(d.vel_ned_m_s)[self.idx].tolist()
            q, a_t = self.q[self.idx].tolist(), p.thrust_acc_m_s2[self.idx].tolist()
            z = self.rot[self.idx, :, 2].tolist()
            self._force_points = [(E.EffectContext(tuple(pos[j]), tuple(vel[j]), tuple(q[j]), a_t[j]), a_t[j], z[j])
                                  for j in range(self.idx.size)]
        return self._force_points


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
        accs = []
        effects = (effect,)
        for c, a_t, z in ctx.force_points():
            scale, acc = E.apply_forces(effects, c)
            if scale != 1.0:  # the thrust scaled along the body z axis
                acc = (acc[0] + -z[0] * (scale - 1.0) * a_t, acc[1] + -z[1] * (scale - 1.0) * a_t,
                       acc[2] + -z[2] * (scale - 1.0) * a_t)
            accs.append(acc)
        if accs:
            out[:, 3:6] = accs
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
        own = np.column_stack([p.out[:, :3], p.acc_model_ned_m_s2, p.yaw_model_rad, p.thrust_acc_m_s2])
        for s in np.unique(d.seg):
            m = np.flatnonzero(d.seg == s)
            t = d.t_s[m]
            tq = np.maximum(t - effect.delay_s, t[0])
            own_m = own[m].copy()
            own_m[:, 6] = np.unwrap(own_m[:, 6])  # heading is interpolated, so never across ±π
            late = np.column_stack([np.interp(tq, t, own_m[:, j]) for j in range(8)])
            out[m, :3] = late[:, :3]
            turn = d.euler_rad[m, 2] - late[:, 6]
            c, sn = np.cos(turn), np.sin(turn)
            out[m, 3] = c * late[:, 3] - sn * late[:, 4]
            out[m, 4] = sn * late[:, 3] + c * late[:, 4]
            out[m, 5] = late[:, 5]
            # the thrust along the measured axis, as simulate() puts it
            out[m, 3:6] += thrust_axis_swap(d.euler_rad[m], late[:, :2], late[:, 7])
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
    if lo == 0 and hi > 0:  # a scale parameter from zero: log-spaced over three decades, and zero
        return np.concatenate([[0.0], np.geomspace(hi * 1e-3, hi, n - 1)])
    return np.linspace(lo, hi, n)


# Effects whose residual is nonlinear in a parameter: that parameter's starts come from a grid
# over its whole plausible range (so a fit does not run to an edge from a poor start).
GRID_PARAM = {"ground_effect": "rotor_radius_m", "thrust_lag": "tau_s", "delay": "delay_s",
              "wind": "drag_1_s", "thrust_curve": "expo"}

# The evidence a named effect needs ("very strong" on the Kass-Raftery scale: 2 ln B ≥ 10);
# the identifiability gate asks whether an effect of plausible size could reach it.
EVIDENCE = 10.0


def structural_problem(cls: type[E.Effect], ctx: Context) -> str:
    """Why the log cannot carry the effect at all ('' when it can)."""
    d = ctx.data
    if cls.REVEALED_BY in ("speed",) or cls is E.Wind:
        if not d.has_velocity:
            return "the log has no velocity"
    if cls is E.GroundEffect and not d.has_height:
        return "the log has no height"
    return ""


def noise_sigma(resid: np.ndarray, ctx: Context) -> np.ndarray:
    """Per-signal residual noise (SCALE units): the RMS of the current residual, floored at a
    fraction of its median so a signal fitted exactly does not weigh infinitely."""
    r = resid[ctx.idx] / SCALE
    rms = np.sqrt(np.mean(r * r, axis=0))
    return np.maximum(rms, max(float(np.median(rms)) * 1e-2, 1e-6))


def _sized_delta(cls: type[E.Effect], ctx: Context, size: dict[str, float] | None = None) -> np.ndarray:
    """delta() of the effect at typical size (or `size`), less what a nested effect explains."""
    typical = cls(**{**cls.TYPICAL, **(size or {})})
    dl = delta(typical, ctx)
    for nested in cls.NESTS:
        ncls = E.EFFECTS[nested]
        shared = {k: v for k, v in typical.params().items() if k in ncls.PARAMS}
        if not shared and nested == "rotor_drag":
            shared = {"d_xy_1_s": typical.params().get("drag_1_s", 0.0),
                      "d_z_1_s": typical.params().get("drag_z_1_s", 0.0)}
        dl = dl - delta(ncls(**shared), ctx)
    return dl


def moved(dn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(signals, samples) an effect's change `dn` (SCALE units, rows = samples) moves: a signal
    whose RMS change is at least 5 % of the largest one's, a sample whose change on those is at
    least 5 % of the 99th percentile's (an effect of a regime is judged where it acts)."""
    size = np.sqrt(np.mean(dn * dn, axis=0))
    acted = size >= 0.05 * size.max() if size.max() > 0 else np.ones(dn.shape[1], bool)
    d = dn[:, acted]
    mag = np.sqrt(np.sum(d * d, axis=1))
    where = mag >= 0.05 * np.percentile(mag, 99) if mag.size and mag.max() > 0 else np.ones(mag.size, bool)
    return acted, where


def _share(dl: np.ndarray, ctx: Context, resid: np.ndarray) -> float:
    """The gain fitting this change would earn if the flight carried it: its share of the
    residual energy where it acts, E_d / (E_d + E_r) (the selection's held-out gain)."""
    dn, rn = dl / SCALE, resid[ctx.idx] / SCALE
    acted, where = moved(dn)
    e_d = float(np.sum(dn[where][:, acted] ** 2))
    e_r = float(np.sum(rn[where][:, acted] ** 2))
    return e_d / (e_d + e_r) if e_d + e_r > 0 else 0.0


def information(cls: type[E.Effect], ctx: Context, resid: np.ndarray,
                size: dict[str, float] | None = None, dl: np.ndarray | None = None) -> tuple[float, float]:
    """(snr², needed): the squared signal-to-noise ratio an effect of typical size (cls.TYPICAL,
    or those parameters replaced by `size`) would leave on this flight, against the current
    residual's noise and with the effective sample size of that (correlated) residual;
    `needed` is what a named effect must reach (EVIDENCE + k ln n_eff, the selection's ΔBIC
    test). For an effect that nests another (wind nests rotor drag) only the part beyond the
    nested one counts. `dl`: that effect's _sized_delta, when the caller has it already."""
    if dl is None:
        dl = _sized_delta(cls, ctx, size)
    sig = noise_sigma(resid, ctx)
    r = resid[ctx.idx] / SCALE
    n_eff = effective_n(r / sig)
    snr2 = float(np.sum((dl / SCALE / sig) ** 2)) * n_eff / max(r.shape[0], 1)
    k = len(free_params(cls))
    return snr2, EVIDENCE + k * math.log(max(n_eff, 2.0))


# bisection steps for a nonlinear effect's smallest detectable size (log-spaced: 2^-7 of the
# range's log span, ~3 % over ground effect's 1-50 cm)
DETECTABLE_STEPS = 7


def smallest_detectable(cls: type[E.Effect], ctx: Context, resid: np.ndarray,
                        min_gain: float) -> float | None:
    """The smallest size of the effect's main parameter (its magnitude; parameters in the same
    unit in their typical proportion, the rest typical) that this flight would have named:
    evidence (snr² ≥ needed, `information`) and a held-out gain of min_gain (`_share`). What a
    failed candidate rules out is "not this big or bigger", and whether that covers a vehicle
    depends on the vehicle (a 6 cm rotor's ground effect is 50 x a 2.3 cm one's in snr²).
    None when no size in the plausible range would be named, or the effect has no main size.
    An effect linear in it (snr² ∝ size²: checked at twice the size) is solved in closed form;
    another by bisection, taken as growing with the size."""
    main = cls.MAIN
    if not main or not cls.TYPICAL.get(main) or structural_problem(cls, ctx):
        return None
    spec = cls.PARAMS[main]
    hi = max(abs(spec.lo), abs(spec.hi))
    typ = abs(cls.TYPICAL[main])
    # the effect's size parameters (those in the main one's unit: drag along every axis, wind
    # north and east) scale together; the rest (the drag a wind acts through) stay typical
    unit = spec.unit
    same = {k: v / typ for k, v in cls.TYPICAL.items() if cls.PARAMS[k].unit == unit}

    def scaled(x: float) -> dict[str, float]:
        return {k: r * x for k, r in same.items()}

    d1 = _sized_delta(cls, ctx, scaled(typ))
    s1, needed = information(cls, ctx, resid, dl=d1)
    s2, _ = information(cls, ctx, resid, scaled(2.0 * typ))
    if s1 > 0.0 and abs(s2 / s1 - 4.0) < 0.04:
        g1 = _share(d1, ctx, resid)
        if not 0.0 < g1 < 1.0 or not 0.0 < min_gain < 1.0:
            return None
        # E_d ∝ size²: the size whose share of the residual is min_gain
        x_gain = typ * math.sqrt(min_gain / (1.0 - min_gain) * (1.0 - g1) / g1)
        x = max(typ * math.sqrt(needed / s1), x_gain)
        return x if x <= hi else None

    def named(x: float) -> bool:
        dl = _sized_delta(cls, ctx, scaled(x))
        snr2, need = information(cls, ctx, resid, dl=dl)
        return snr2 >= need and _share(dl, ctx, resid) >= min_gain

    lo = max(abs(spec.lo), hi * 1e-3) if spec.lo >= 0 else hi * 1e-3
    if not named(hi):
        return None
    if named(lo):
        return lo
    for _ in range(DETECTABLE_STEPS):
        mid = math.sqrt(lo * hi)
        if named(mid):
            hi = mid
        else:
            lo = mid
    return hi


def reveal(cls: type[E.Effect], ctx: Context, factor: float) -> str:
    """What flight would reveal the effect, from this flight's information: `factor` is how
    much more information (snr²) a typical-size effect needs than this flight gives."""
    d = ctx.data
    idx = ctx.idx
    dur = idx.size * d.dt_s
    f = max(factor, 1.0)
    how = cls.REVEALED_BY
    if how == "speed" and d.has_velocity:
        v_rms = float(np.sqrt(np.mean(np.sum(d.vel_ned_m_s[idx] ** 2, axis=1))))
        p = 4.0 if cls is E.QuadraticDrag else 2.0  # information ∝ Σ|v|^p
        return (f"fly at ≥ {max(v_rms, 0.05) * f ** (1 / p):.1f} m/s for {dur:.0f} s "
                f"(this flight: RMS speed {v_rms:.2f} m/s), or {f * dur:.0f} s at this speed")
    if how == "height" and d.has_height:
        r_typ = cls.TYPICAL.get("rotor_radius_m", 0.06)
        h_low = 4.0 * r_typ  # two rotor diameters: T/T∞ - 1 = 1/255, a 0.4 % thrust rise
        low_s = float(np.sum(d.height_m[idx] < h_low)) * d.dt_s
        need = f"≥ {f * low_s:.0f} s in all" if low_s >= 1.0 else "several seconds"
        return (f"fly low passes below {h_low:.2f} m (2 rotor diameters of a {r_typ * 100:.0f} cm rotor), "
                f"{need}; this flight spent {low_s:.1f} s there"
                + ("" if d.ground_known else "; the ground height was assumed: log it (or start on the ground)"))
    if how == "heading":
        yaw = np.unwrap(d.euler_rad[idx, 2])
        span = float(np.degrees(np.ptp(yaw)))
        return (f"turn through the whole compass (this flight covered {span:.0f}° of heading) and fly "
                f"{f * dur:.0f} s, so a world-fixed push and a body-fixed tilt differ")
    if how == "time":
        return f"fly ≥ {dur * f ** (1 / 3):.0f} s on one battery (this flight: {dur:.0f} s)"
    if how == "thrust":
        u = d.cmd[idx, 3]
        spread = float(np.percentile(u, 95) - np.percentile(u, 5))
        return (f"vary the thrust command over a 5-95 % spread of ≥ {spread * f ** 0.25:.2f} "
                f"(this flight: {spread:.2f}), e.g. climbs and descents")
    if how == "dynamics":
        return f"fly {f:.1f}× as many command steps/doublets (or {math.sqrt(f):.1f}× sharper ones)"
    return f"a flight {f:.1f}× as long in the regime the effect acts in"


def not_identifiable_reason(cls: type[E.Effect], ctx: Context, resid: np.ndarray) -> str:
    """'' when a typical-size effect would show on this flight, else why not (user units) and
    what flight would reveal it."""
    why = structural_problem(cls, ctx)
    if why:
        return why
    snr2, needed = information(cls, ctx, resid)
    if snr2 >= needed:
        return ""
    typ = ", ".join(f"{k} = {v:g} {cls.PARAMS[k].unit}" for k, v in cls.TYPICAL.items() if k in cls.PARAMS)
    return (f"a typical {cls.NAME} ({typ}) would leave a signal-to-noise ratio of {math.sqrt(max(snr2, 0)):.1f} "
            f"on this flight, {math.sqrt(needed):.1f} needed; to reveal it: "
            f"{reveal(cls, ctx, needed / max(snr2, 1e-9))}")


def excitation_problem(cls: type[E.Effect], ctx: Context, resid: np.ndarray | None = None) -> str:
    """Why this flight cannot reveal the effect ('' when it can): structural gaps in the log,
    else the information a typical-size effect would carry against the residual noise
    (`resid`, default: the measured-minus-predicted residual of ctx)."""
    if resid is None:
        from ground.discrepancy.simulate import residual

        resid = residual(ctx.data, ctx.pred)
    return not_identifiable_reason(cls, ctx, resid)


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


def _starts(cls: type[E.Effect], names: list[str], ctx: Context, cost) -> list[np.ndarray]:
    """Starting points: zero and typical strength, a grid over a nonlinear parameter's whole
    plausible range (best two grid points), and data-derived ones where the physics gives them."""
    typ = np.array([cls.TYPICAL.get(n, cls.PARAMS[n].lo) for n in names])
    starts = [np.array([max(cls.PARAMS[n].lo, 0.0) for n in names]), typ]
    gp = GRID_PARAM.get(cls.NAME)
    if gp in names:
        j = names.index(gp)
        grid = _grid(cls.PARAMS[gp], 14)
        cands = []
        for g in grid:
            x = typ.copy()
            x[j] = g
            cands.append((cost(x), x))
        cands.sort(key=lambda t: t[0])
        starts = [c[1] for c in cands[:2]] + [starts[0]]
    if cls is E.BatterySag:  # the base model's thrust holds at the charge used mid-flight
        used = np.cumsum(np.clip(ctx.data.cmd[:, 3], 0, None)) * ctx.data.dt_s
        x = typ.copy()
        x[names.index("used_ref_s")] = float(np.mean(used[ctx.idx]))
        starts.append(x)
    return starts


def fit(cls: type[E.Effect], ctx: Context, resid: np.ndarray, check_excitation: bool = False,
        offset: np.ndarray | None = None) -> CandidateFit:
    """Least-squares fit of one effect to `resid` ((n, 6), all samples) on ctx.idx. `offset`
    ((len(idx), 6)) is added to the residual first: the change of a named effect this one
    would replace, taken back out. `check_excitation` refuses before fitting when the flight
    carries too little information (the selection instead fits and asks afterwards)."""
    r = resid[ctx.idx] / SCALE
    if offset is not None:
        r = r + offset / SCALE
    sse0 = float(np.sum((resid[ctx.idx] / SCALE) ** 2))
    names = free_params(cls)
    why = structural_problem(cls, ctx) or (excitation_problem(cls, ctx, resid) if check_excitation else "")
    if why:
        return CandidateFit(cls.NAME, None, {}, {}, sse0, sse0, r.shape[0], len(names), False, why)
    fixed = {f.name: f.default for f in fields(cls) if f.name in cls.FIXED}
    specs = [cls.PARAMS[n] for n in names]
    lo = np.array([s.lo for s in specs])
    hi = np.array([s.hi for s in specs])

    def res(x):
        return ((r - delta(_build(cls, names, x, fixed), ctx) / SCALE)).ravel()

    interior = lambda x: np.clip(x, lo + 1e-3 * (hi - lo), hi - 1e-3 * (hi - lo))  # noqa: E731
    sol = None
    for x0 in _starts(cls, names, ctx, lambda x: float(np.sum(res(interior(x)) ** 2))):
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
    sse_after = sse1 if offset is None else float(np.sum((resid[ctx.idx] / SCALE - (delta(eff, ctx) - offset)
                                                          / SCALE) ** 2))
    return CandidateFit(cls.NAME, eff, eff.params(), stderr, sse0, sse_after, r.shape[0], len(names), True, "",
                        at_bound)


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
