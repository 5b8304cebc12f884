"""The hybrid identified vehicle (thesis §III): four black-box subsystems plus kinematics.

    roll_ref -> roll,  pitch_ref -> pitch,  yaw_rate_ref -> yaw rate   (PM or GP-NARX)
    thrust_norm -> thrust [N]                                            (static gain, FOPDT or GP-NARX)

then, in NED/FRD (DESIGN §3 converted from the thesis's z-up frame):

    a_ned = R(φ, θ, ψ) (0, 0, -T/m) + (0, 0, g),   v̇ = a,  ṗ = v,  ψ̇ = yaw rate,

with ground contact (rest on the ground without sinking while T <= m g; lift off above it).
Every subsystem may carry both a process model and a GP; `use` picks the one flown, and
validation reports both.

Rates: a process model is continuous-time and is discretised exactly at the caller's dt
(cached per dt), so flying it at 400 Hz loses nothing. A GP-NARX is discrete at its sample
time (typically 100 Hz): it is advanced at that rate with a sub-step accumulator, and the
output is interpolated between y[k] and y[k+1] — y[k+1] depends only on inputs up to t_k,
so this is causal and adds no lag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from models import frames
from models.arx import Arx
from models.process import Fopdt, FopdtStepper, StaticGain
from models.effects import Effect, EffectContext, EffectSet, apply_forces, effects_from_list
from models.schema import Fields, SchemaError, open_document
from models.vehicle import GRAVITY_M_S2, PilotCommand, VehicleState

KIND = "hybrid"
SCHEMA_VERSION = 1
SUBSYSTEMS = ("roll", "pitch", "yaw_rate", "thrust")
PM_TYPES = {"fopdt": Fopdt, "static": StaticGain}


@dataclass(frozen=True)
class Subsystem:
    """One identified input -> output map. pm: Fopdt | StaticGain; gp: models.narx.NarxModel."""

    use: str  # "pm" or "gp"
    pm: Fopdt | StaticGain | None = None
    gp: Any = None
    gp_dt_s: float = 0.01  # the GP-NARX's sample time
    arx: Arx | None = None  # the ARX baseline fitted with it: reported by validate, never flown

    def __post_init__(self) -> None:
        if self.use not in ("pm", "gp"):
            raise ValueError(f"Subsystem.use must be 'pm' or 'gp', got {self.use!r}")
        if getattr(self, self.use) is None:
            raise ValueError(f"Subsystem.use is {self.use!r} but no such model is given")

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"use": self.use}
        if self.pm is not None:
            d["pm"] = self.pm.to_dict()
        if self.gp is not None:
            d["gp"] = {"sample_time_s": float(self.gp_dt_s), "narx": self.gp.to_dict()}
        if self.arx is not None:
            d["arx"] = self.arx.to_dict()
        return d

    @classmethod
    def from_fields(cls, fl: Fields, source: str) -> "Subsystem":
        use = fl.get_str("use", choices=("pm", "gp"))
        pm = gp = None
        gp_dt = 0.01
        if fl.has("pm"):
            pf = fl.get_mapping("pm")
            kind = pf.get_str("type", choices=tuple(PM_TYPES))
            try:
                pm = PM_TYPES[kind].from_fields(pf)
            except ValueError as e:
                if isinstance(e, SchemaError):
                    raise
                raise SchemaError(f"{source}: '{pf.key('type')}' model invalid: {e}") from None
        if fl.has("gp"):
            from models.narx import NarxModel  # only GP models pay for importing the GP code

            gf = fl.get_mapping("gp")
            gp_dt = gf.get_float("sample_time_s", positive=True)
            gp = NarxModel.from_dict(gf.get_any("narx"), source, gf.key("narx"))
            gf.done()
        arx = Arx.from_fields(fl.get_mapping("arx")) if fl.has("arx") else None
        fl.done()
        if (pm if use == "pm" else gp) is None:
            raise fl.error("use", f"is {use!r} but the subsystem has no '{use}' model")
        return cls(use, pm, gp, gp_dt, arx)


# ------------------------------------------------------------------ per-subsystem runners


class _StaticRunner:
    __slots__ = ("m", "y")

    def __init__(self, m: StaticGain):
        self.m = m
        self.y = 0.0

    def reset(self, y0: float, u0: float) -> None:
        self.y = y0

    def step(self, u: float, dt: float) -> float:
        self.y = self.m.k * u + self.m.bias
        return self.y


class _FopdtRunner:
    """Exact discretisation at whatever dt the caller uses (re-discretised if dt changes)."""

    __slots__ = ("m", "st", "y0", "u0")

    def __init__(self, m: Fopdt):
        self.m = m
        self.st: FopdtStepper | None = None
        self.y0, self.u0 = 0.0, 0.0

    @property
    def y(self) -> float:
        return self.st.y if self.st is not None else self.y0

    def reset(self, y0: float, u0: float) -> None:
        self.y0, self.u0 = y0, u0
        if self.st is not None:
            self.st.reset(y0, u0)

    def step(self, u: float, dt: float) -> float:
        st = self.st
        if st is None or st.dt_s != dt:
            y, u_prev = (self.y0, self.u0) if st is None else (st.y, st._buf[st._head])
            st = self.st = FopdtStepper(self.m, dt, y)
            st.reset(y, u_prev)
        return st.step(u)


class _NarxRunner:
    """A discrete GP-NARX at its own sample time, interpolated for any caller dt.

    Keeps the regressor [y(t-1)..y(t-L), u(t-1-d)..u(t-L-d)] (models.narx order) in plain
    lists and calls the GP's fast single-point mean once per model sample.
    """

    __slots__ = ("narx", "gp", "ts", "lags", "delay", "yh", "uh", "x", "y_next", "phase", "need", "y")

    def __init__(self, narx: Any, ts: float):
        import numpy as np  # only GP subsystems need numpy in the loop

        self.narx = narx
        self.gp = narx.gp
        self.ts = float(ts)
        self.lags = int(narx.lags)
        self.delay = int(narx.delay)
        self.x = np.zeros(2 * self.lags)
        self.reset(0.0, 0.0)

    def reset(self, y0: float, u0: float) -> None:
        self.yh = [y0] * self.lags  # newest first: y[k], y[k-1], ...
        self.uh = [u0] * (self.lags + self.delay)  # newest first, after the sample: u[k], u[k-1], ...
        self.y_next = y0
        self.y = y0
        self.phase = 0.0
        self.need = True

    def _predict(self) -> float:
        x, L, d = self.x, self.lags, self.delay
        x[:L] = self.yh
        x[L:] = self.uh[d:d + L]
        return self.narx.mean_one(x)

    def step(self, u: float, dt: float) -> float:
        ts = self.ts
        remaining = dt
        eps = 1e-9 * ts
        while True:
            if self.need:  # at a sample instant t_k: u is u[k]; predict y[k+1]
                self.uh.insert(0, u)
                self.uh.pop()
                self.y_next = self._predict()
                self.need = False
            take = min(remaining, ts - self.phase)
            self.phase += take
            remaining -= take
            if self.phase >= ts - eps:
                self.yh.insert(0, self.y_next)
                self.yh.pop()
                self.phase = 0.0
                self.need = True
            if remaining <= eps:
                break
        y0 = self.yh[0]
        self.y = y0 if self.need else y0 + (self.y_next - y0) * (self.phase / ts)
        return self.y

    def steady_output(self, u: float, iters: int = 400) -> float:
        """Output after holding u for `iters` samples from the current output."""
        self.reset(self.yh[0], u)
        for _ in range(iters):
            self.uh.insert(0, u)
            self.uh.pop()
            self.yh.insert(0, self._predict())
            self.yh.pop()
        return self.yh[0]


def make_runner(sub: Subsystem):
    """The stateful stepper flying this subsystem's `use` model (reset(y0, u0), step(u, dt))."""
    if sub.use == "gp":
        return _NarxRunner(sub.gp, sub.gp_dt_s)
    return _StaticRunner(sub.pm) if isinstance(sub.pm, StaticGain) else _FopdtRunner(sub.pm)


# ------------------------------------------------------------------ the vehicle


@dataclass(frozen=True)
class HybridConfig:
    roll: Subsystem
    pitch: Subsystem
    yaw_rate: Subsystem
    thrust: Subsystem  # output in newtons
    mass_kg: float = 1.0  # scales thrust to acceleration; with accelerometer-only data it is a choice
    gravity_m_s2: float = GRAVITY_M_S2
    tilt_max_rad: float = math.radians(45.0)  # reference clamps, as the autopilot applies them
    yaw_rate_max_rad_s: float = math.radians(200.0)
    name: str = "hybrid"
    notes: str = ""  # provenance: data, command, what the data could not identify
    # [min, max] of each command in the identification data (validate flags extrapolation)
    training_range: dict[str, tuple[float, float]] = field(default_factory=dict)

    def subsystem(self, name: str) -> Subsystem:
        return getattr(self, name)


class HybridVehicle:
    """Implements models.vehicle.VehicleModel with identified subsystems."""

    def __init__(self, config: HybridConfig, effects: tuple[Effect, ...] = ()):
        self.config = c = config
        self._g = c.gravity_m_s2
        self._inv_m = 1.0 / c.mass_kg
        self._weight_n = c.mass_kg * c.gravity_m_s2  # the ground-contact test, once rather than per tick
        # Physical effects added by the discrepancy workflow (models/effects.py): command
        # filters before the subsystems, force terms in the kinematics.
        self.effects = EffectSet(tuple(effects))
        self._hover = self._solve_hover()
        self.reset()

    # -- VehicleModel ---------------------------------------------------------------------
    @property
    def hover_thrust_norm(self) -> float:
        return self._hover

    @property
    def state(self) -> VehicleState:
        return self._state

    def with_use(self, use: dict[str, str]) -> "HybridVehicle":
        """A copy flying other methods, e.g. {'roll': 'gp'} or every subsystem 'pm'."""
        c = self.config
        subs = {n: replace(c.subsystem(n), use=use.get(n, c.subsystem(n).use)) for n in SUBSYSTEMS}
        return HybridVehicle(replace(c, **subs), self.effects.effects)

    def with_effects(self, effects: tuple[Effect, ...]) -> "HybridVehicle":
        """A copy with `effects` added to its own."""
        return HybridVehicle(self.config, self.effects.effects + tuple(effects))

    def reanchor(self, pos_ned_m: tuple, vel_ned_m_s: tuple, yaw_rad: float) -> None:
        """Move position, velocity and heading (the integrals that drift in open-loop replay),
        keeping attitude, rates and the subsystems' state."""
        self._pos = tuple(float(v) for v in pos_ned_m)
        self._vel = tuple(float(v) for v in vel_ned_m_s)
        self._att = (self._att[0], self._att[1], float(yaw_rad))
        self._state = self._snapshot(self._acc(), (0.0, 0.0, self._yaw_rate), False)

    def reset(self, initial_state: VehicleState | None = None) -> VehicleState:
        c = self.config
        s = initial_state or VehicleState()
        self.effects.reset()
        self._runners = {n: make_runner(c.subsystem(n)) for n in SUBSYSTEMS}
        self._run = tuple(self._runners[n] for n in SUBSYSTEMS)  # step's order, no dict look-ups per tick
        roll, pitch, yaw = s.euler_rad
        airborne = s.pos_ned_m[2] < 0.0 or not s.on_ground
        if not airborne:
            roll = pitch = 0.0
        yaw_rate = s.euler_rates_rad_s[2] if airborne else 0.0
        thrust = c.mass_kg * self._g if airborne else 0.0
        u_thrust = self._hover if airborne else 0.0
        for name, y0, u0 in (("roll", roll, roll), ("pitch", pitch, pitch), ("yaw_rate", yaw_rate, yaw_rate),
                             ("thrust", thrust, u_thrust)):
            sub = c.subsystem(name)
            if sub.pm is not None and not isinstance(sub.pm, StaticGain):
                u0 = sub.pm.steady_input(y0)
            self._runners[name].reset(y0, u0)
        self._pos = tuple(s.pos_ned_m)
        self._vel = tuple(s.vel_ned_m_s) if airborne else (0.0, 0.0, 0.0)
        self._att = (roll, pitch, yaw)
        self._yaw_rate = yaw_rate
        self._thrust = thrust
        self._state = self._snapshot((0.0, 0.0, 0.0) if not airborne else self._acc(), (0.0, 0.0, yaw_rate),
                                     not airborne)
        return self._state

    def step(self, cmd: PilotCommand, dt: float) -> VehicleState:
        c = self.config
        r_roll, r_pitch, r_yaw_rate, r_thrust = self._run
        weight = self._weight_n
        if self.effects.filters:
            cmd = self.effects.filter_command(cmd, dt)
        tmax, ymax = c.tilt_max_rad, c.yaw_rate_max_rad_s
        thrust_in = cmd.thrust_norm if cmd.thrust_norm == cmd.thrust_norm else 0.0
        thrust_in = 0.0 if thrust_in < 0.0 else 1.0 if thrust_in > 1.0 else thrust_in
        thrust = r_thrust.step(thrust_in, dt)
        self._thrust = thrust = thrust if thrust > 0.0 else 0.0
        roll0, pitch0, yaw0 = self._att
        x, y, z = self._pos
        on_ground = z >= 0.0 and self._vel[2] >= 0.0 and thrust <= weight
        if on_ground:
            # the legs hold the vehicle level and still; the attitude loops idle (as the
            # physics vehicle's controller does when landed)
            for run in (r_roll, r_pitch, r_yaw_rate):
                run.reset(0.0, 0.0)
            self._att = (0.0, 0.0, yaw0)
            self._yaw_rate = 0.0
            self._pos, self._vel = (x, y, 0.0), (0.0, 0.0, 0.0)
            self._state = self._snapshot((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), True)
            return self._state
        roll = r_roll.step(_clamp(cmd.roll_ref_rad, tmax), dt)
        pitch = r_pitch.step(_clamp(cmd.pitch_ref_rad, tmax), dt)
        yaw_rate = r_yaw_rate.step(_clamp(cmd.yaw_rate_ref_rad_s, ymax), dt)
        yaw = frames.wrap_pi(yaw0 + 0.5 * (self._yaw_rate + yaw_rate) * dt)
        self._att = (roll, pitch, yaw)
        self._yaw_rate = yaw_rate
        q = frames.quat_from_euler(roll, pitch, yaw)  # once: the acceleration and the snapshot share it
        ax, ay, az = acc = self._acc(q)
        vx, vy, vz = self._vel
        # constant acceleration over the step: exact for the held thrust and attitude
        x, y, z = x + (vx + 0.5 * ax * dt) * dt, y + (vy + 0.5 * ay * dt) * dt, z + (vz + 0.5 * az * dt) * dt
        vx, vy, vz = vx + ax * dt, vy + ay * dt, vz + az * dt
        landed = False
        if z >= 0.0:  # the ground is a rigid plane: no sinking
            z = 0.0
            if thrust <= weight:
                vx = vy = vz = 0.0
                acc = (0.0, 0.0, 0.0)
                landed = True
            else:
                vz = min(vz, 0.0)
        self._pos, self._vel = (x, y, z), (vx, vy, vz)
        euler_dot = ((roll - roll0) / dt, (pitch - pitch0) / dt, yaw_rate)
        self._state = self._snapshot(acc, euler_dot, landed, q)
        return self._state

    # -- helpers --------------------------------------------------------------------------
    def _acc(self, q: frames.Quat | None = None) -> frames.Vec3:
        """Kinematic acceleration at the current attitude (q: its quaternion, when known)."""
        if q is None:
            q = frames.quat_from_euler(*self._att)
        a_t = self._thrust * self._inv_m
        ex = ey = ez = 0.0
        if self.effects.force_effects:
            scale, (ex, ey, ez) = apply_forces(self.effects.force_effects,
                                               EffectContext(self._pos, self._vel, q, a_t))
            a_t *= scale
        fx, fy, fz = frames.quat_rotate(q, (0.0, 0.0, -a_t))
        return (fx + ex, fy + ey, fz + self._g + ez)

    def _snapshot(self, acc: frames.Vec3, euler_dot: frames.Vec3, on_ground: bool,
                  q: frames.Quat | None = None) -> VehicleState:
        att = self._att
        if q is None:
            q = frames.quat_from_euler(*att)
        f_body = frames.quat_rotate_inv(q, (acc[0], acc[1], acc[2] - self._g))
        # positional (field order: pos, vel, acc, q, omega, specific force, thrust, rotors,
        # on_ground): building it by keyword costs more, once per tick
        return VehicleState(self._pos, self._vel, acc, q, frames.body_rates_from_euler_rates(att, euler_dot),
                            f_body, self._thrust, (), on_ground)

    @property
    def hover_problem(self) -> str:
        """Why the thrust subsystem flown cannot hover ('' when it can): see solve_hover."""
        return self._hover_problem

    def _solve_hover(self) -> float:
        u, self._hover_problem = solve_hover(self.config.thrust, self.config.mass_kg * self.config.gravity_m_s2)
        return u

    # -- YAML -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        c = self.config
        return {
            "kind": KIND, "schema_version": SCHEMA_VERSION, "name": c.name, "notes": c.notes,
            "mass_kg": float(c.mass_kg), "gravity_m_s2": float(c.gravity_m_s2),
            "tilt_max_rad": float(c.tilt_max_rad), "yaw_rate_max_rad_s": float(c.yaw_rate_max_rad_s),
            "subsystems": {n: c.subsystem(n).to_dict() for n in SUBSYSTEMS},
            **({"training_range": {k: [float(a), float(b)] for k, (a, b) in c.training_range.items()}}
               if c.training_range else {}),
            **({"effects": self.effects.to_list()} if self.effects.effects else {}),
        }

    @classmethod
    def from_dict(cls, doc: dict[str, Any], source: str = "<dict>") -> "HybridVehicle":
        top = open_document(doc, source, KIND, SCHEMA_VERSION)
        d = HybridConfig.__dataclass_fields__
        name = top.get_str("name", "hybrid")
        notes = top.get_str("notes", "")
        mass = top.get_float("mass_kg", positive=True)
        grav = top.get_float("gravity_m_s2", GRAVITY_M_S2, positive=True)
        tilt = top.get_float("tilt_max_rad", d["tilt_max_rad"].default, positive=True, max=math.pi / 2)
        ymax = top.get_float("yaw_rate_max_rad_s", d["yaw_rate_max_rad_s"].default, positive=True)
        sf = top.get_mapping("subsystems")
        subs = {n: Subsystem.from_fields(sf.get_mapping(n), source) for n in SUBSYSTEMS}
        sf.done()
        effects = effects_from_list(top.get_any("effects", []), source)
        trained = {}
        if top.has("training_range"):
            raw = top.get_any("training_range")
            tr = top.get_mapping("training_range")
            for k in raw:
                lo, hi = tr.get_floats(k, 2)
                trained[str(k)] = (lo, hi)
            tr.done()
        top.done()
        vehicle = cls(HybridConfig(**subs, mass_kg=mass, gravity_m_s2=grav, tilt_max_rad=tilt,
                                   yaw_rate_max_rad_s=ymax, name=name, notes=notes,
                                   training_range=trained), effects)
        if vehicle.hover_problem:  # flown, it would climb away or never leave the ground
            raise SchemaError(f"{source}: 'subsystems.thrust' cannot hover: {vehicle.hover_problem}")
        return vehicle


def steady_thrust(sub: Subsystem, u: float, y0: float = 0.0) -> float:
    """Thrust [N] the flown thrust model settles at when the command u is held (a GP-NARX
    from the output y0, as a vehicle near hover starts from the weight)."""
    if sub.use == "pm":
        return sub.pm.k * u + sub.pm.bias  # steady state of a static gain and of a FOPDT
    run = _NarxRunner(sub.gp, sub.gp_dt_s)
    run.reset(y0, u)
    return run.steady_output(u, 400)


def solve_hover(sub: Subsystem, weight_n: float, margin_n: float = 0.0) -> tuple[float, str]:
    """(hover command, problem): the command in [0, 1] whose steady thrust is the weight.

    Hover exists only where the thrust map crosses the weight inside the command range,
    with the weight more than `margin_n` above the thrust at zero command and below the
    thrust at full command (a controller needs authority both ways; the caller derives
    the margin from the map's noise). Without a crossing the problem says why and the
    command returned is the end nearest to one (never a bisection collapsed onto 0 or 1).
    """
    lo_t, hi_t = steady_thrust(sub, 0.0, weight_n), steady_thrust(sub, 1.0, weight_n)
    if not (math.isfinite(lo_t) and math.isfinite(hi_t)):
        return 0.5, f"steady thrust is not finite (u=0: {lo_t}, u=1: {hi_t})"
    if lo_t >= weight_n - margin_n:
        return 0.0, (f"thrust at zero command is {lo_t:.3g} N, not below the weight {weight_n:.3g} N"
                     + (f" by the margin {margin_n:.2g} N" if margin_n > 0 else ""))
    if hi_t <= weight_n + margin_n:
        return 1.0, (f"thrust at full command is {hi_t:.3g} N, not above the weight {weight_n:.3g} N"
                     + (f" by the margin {margin_n:.2g} N" if margin_n > 0 else ""))
    if sub.use == "pm":
        return min(max(sub.pm.steady_input(weight_n), 0.0), 1.0), ""
    run = _NarxRunner(sub.gp, sub.gp_dt_s)
    lo, hi = 0.0, 1.0  # f(lo) < weight < f(hi): bisection keeps that bracket
    run.reset(weight_n, 0.5)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if run.steady_output(mid, 200) < weight_n:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi), ""


def _clamp(v: float, lim: float) -> float:
    """Clamp to ±lim; NaN becomes 0 (a bad command must never reach the model)."""
    return lim if v > lim else -lim if v < -lim else v if v == v else 0.0
