"""Physical effects: small parametric terms with a name, a physical reading, units and
plausible ranges, that a model may be missing (DESIGN §6).

Each effect acts through one or more of three hooks, so the same code serves the truth plant
(inside its RK4 derivative, to make data with the effect hidden in it) and an identified
model (to add the effect the discrepancy workflow found):
- `thrust_scale(ctx)`: multiplies the collective thrust (ground effect);
- `accel_ned(ctx)`: adds a world-frame acceleration [m/s²] (drag, wind, attitude bias);
- `make_filter()`: a stateful filter on the pilot command (delay, thrust lag, thrust curve,
  battery sag), applied before the model sees the command.
All hooks are pure functions of their arguments; filters hold their own state.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields
from typing import Any, ClassVar, NamedTuple

from models import frames
from models.schema import Fields, SchemaError
from models.vehicle import PilotCommand


class EffectContext(NamedTuple):
    pos_ned_m: frames.Vec3
    vel_ned_m_s: frames.Vec3
    q_wxyz: frames.Quat
    thrust_acc_m_s2: float  # collective thrust / mass, along -z body


class ParamSpec(NamedTuple):
    unit: str
    lo: float  # plausible range: fits outside it are rejected as unphysical
    hi: float
    reading: str


class CommandFilter:
    """Stateful transformation of the pilot command stream (one per model instance)."""

    def reset(self) -> None:  # pragma: no cover - overridden where state exists
        pass

    def apply(self, cmd: PilotCommand, dt: float) -> PilotCommand:
        raise NotImplementedError


@dataclass(frozen=True)
class Effect:
    NAME: ClassVar[str] = ""
    READING: ClassVar[str] = ""
    PARAMS: ClassVar[dict[str, ParamSpec]] = {}
    MAIN: ClassVar[str] = ""  # the parameter the workflow reports first
    ACTS_ON: ClassVar[tuple[str, ...]] = ()  # FlightLog signal names it changes
    FIXED: ClassVar[tuple[str, ...]] = ()  # hyper-parameters not fitted (physical constants)
    # A typical strength (literature / DESIGN §6): the discrepancy workflow asks whether an
    # effect this strong would show on a flight before it trusts a "not found".
    TYPICAL: ClassVar[dict[str, float]] = {}

    def thrust_scale(self, ctx: EffectContext) -> float:
        return 1.0

    def accel_ned(self, ctx: EffectContext) -> frames.Vec3:
        return (0.0, 0.0, 0.0)

    def make_filter(self) -> CommandFilter | None:
        return None

    @property
    def has_force(self) -> bool:
        return type(self).accel_ned is not Effect.accel_ned or type(self).thrust_scale is not Effect.thrust_scale

    def params(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.NAME, "params": self.params()}


def _body_to_ned(q, v):
    return frames.quat_rotate(q, v)


@dataclass(frozen=True)
class LinearDrag(Effect):
    d_x_1_s: float = 0.0
    d_y_1_s: float = 0.0
    d_z_1_s: float = 0.0
    NAME: ClassVar[str] = "linear_drag"
    READING: ClassVar[str] = "rotor (blade-flapping) and body drag proportional to airspeed, per body axis"
    PARAMS: ClassVar[dict[str, ParamSpec]] = {
        "d_x_1_s": ParamSpec("1/s", 0.0, 2.0, "body-x drag per unit mass"),
        "d_y_1_s": ParamSpec("1/s", 0.0, 2.0, "body-y drag per unit mass"),
        "d_z_1_s": ParamSpec("1/s", 0.0, 2.0, "body-z drag per unit mass"),
    }
    MAIN: ClassVar[str] = "d_x_1_s"
    TYPICAL: ClassVar[dict[str, float]] = {"d_x_1_s": 0.45, "d_y_1_s": 0.45, "d_z_1_s": 0.2}
    ACTS_ON: ClassVar[tuple[str, ...]] = ("ax_ned_m_s2", "ay_ned_m_s2", "az_ned_m_s2")

    def accel_ned(self, ctx: EffectContext) -> frames.Vec3:
        vb = frames.quat_rotate_inv(ctx.q_wxyz, ctx.vel_ned_m_s)
        return _body_to_ned(ctx.q_wxyz, (-self.d_x_1_s * vb[0], -self.d_y_1_s * vb[1], -self.d_z_1_s * vb[2]))


@dataclass(frozen=True)
class QuadraticDrag(Effect):
    k_1_m: float = 0.0
    NAME: ClassVar[str] = "quadratic_drag"
    READING: ClassVar[str] = "parasitic (form) drag ½ρC_dA|v|v / m of the airframe"
    PARAMS: ClassVar[dict[str, ParamSpec]] = {"k_1_m": ParamSpec("1/m", 0.0, 1.0, "½ρC_dA / m")}
    MAIN: ClassVar[str] = "k_1_m"
    TYPICAL: ClassVar[dict[str, float]] = {"k_1_m": 0.05}
    ACTS_ON: ClassVar[tuple[str, ...]] = ("ax_ned_m_s2", "ay_ned_m_s2", "az_ned_m_s2")

    def accel_ned(self, ctx: EffectContext) -> frames.Vec3:
        vx, vy, vz = ctx.vel_ned_m_s
        s = -self.k_1_m * math.sqrt(vx * vx + vy * vy + vz * vz)
        return (s * vx, s * vy, s * vz)


@dataclass(frozen=True)
class GroundEffect(Effect):
    rotor_radius_m: float = 0.12
    NAME: ClassVar[str] = "ground_effect"
    READING: ClassVar[str] = "Cheeseman-Bennett: thrust rises near the ground, T/T∞ = 1/(1 - (R/4h)²)"
    PARAMS: ClassVar[dict[str, ParamSpec]] = {"rotor_radius_m": ParamSpec("m", 0.02, 0.5, "rotor radius R")}
    MAIN: ClassVar[str] = "rotor_radius_m"
    TYPICAL: ClassVar[dict[str, float]] = {"rotor_radius_m": 0.12}
    ACTS_ON: ClassVar[tuple[str, ...]] = ("az_ned_m_s2",)

    def thrust_scale(self, ctx: EffectContext) -> float:
        # height of the rotor plane above the ground plane z_ned = 0; the formula holds for
        # h/R > 0.5, below that it is held at its h = R/2 value (T/T∞ = 4/3).
        h = max(-ctx.pos_ned_m[2], 0.5 * self.rotor_radius_m)
        r = self.rotor_radius_m / (4.0 * h)
        return 1.0 / (1.0 - r * r)


@dataclass(frozen=True)
class Wind(Effect):
    wind_n_m_s: float = 0.0
    wind_e_m_s: float = 0.0
    drag_1_s: float = 0.5  # fixed: DESIGN §6's typical linear drag 0.4-0.55 1/s
    NAME: ClassVar[str] = "wind"
    READING: ClassVar[str] = "constant wind: the mean force it exerts through drag, drag·w per unit mass"
    PARAMS: ClassVar[dict[str, ParamSpec]] = {
        "wind_n_m_s": ParamSpec("m/s", -15.0, 15.0, "wind towards north"),
        "wind_e_m_s": ParamSpec("m/s", -15.0, 15.0, "wind towards east"),
        "drag_1_s": ParamSpec("1/s", 0.05, 2.0, "linear drag the wind acts through (fixed)"),
    }
    MAIN: ClassVar[str] = "wind_n_m_s"
    TYPICAL: ClassVar[dict[str, float]] = {"wind_n_m_s": 3.0, "wind_e_m_s": 0.0}
    ACTS_ON: ClassVar[tuple[str, ...]] = ("ax_ned_m_s2", "ay_ned_m_s2")
    FIXED: ClassVar[tuple[str, ...]] = ("drag_1_s",)

    def accel_ned(self, ctx: EffectContext) -> frames.Vec3:
        return (self.drag_1_s * self.wind_n_m_s, self.drag_1_s * self.wind_e_m_s, 0.0)


@dataclass(frozen=True)
class AttitudeBias(Effect):
    roll_bias_rad: float = 0.0
    pitch_bias_rad: float = 0.0
    NAME: ClassVar[str] = "attitude_bias"
    READING: ClassVar[str] = "thrust axis tilted from the measured body z (CoG offset, bent arms, IMU misalignment)"
    PARAMS: ClassVar[dict[str, ParamSpec]] = {
        "roll_bias_rad": ParamSpec("rad", -0.2, 0.2, "thrust-axis tilt about body x"),
        "pitch_bias_rad": ParamSpec("rad", -0.2, 0.2, "thrust-axis tilt about body y"),
    }
    MAIN: ClassVar[str] = "roll_bias_rad"
    TYPICAL: ClassVar[dict[str, float]] = {"roll_bias_rad": 0.03, "pitch_bias_rad": 0.0}
    ACTS_ON: ClassVar[tuple[str, ...]] = ("ax_ned_m_s2", "ay_ned_m_s2")

    def accel_ned(self, ctx: EffectContext) -> frames.Vec3:
        # thrust along the tilted axis minus thrust along body z: the difference only
        qb = frames.quat_from_euler(self.roll_bias_rad, self.pitch_bias_rad, 0.0)
        t = ctx.thrust_acc_m_s2
        tilted = frames.quat_rotate(qb, (0.0, 0.0, -t))
        return _body_to_ned(ctx.q_wxyz, (tilted[0], tilted[1], tilted[2] + t))


# ---------------------------------------------------------------- command-side effects

class _Delay(CommandFilter):
    """Output = input at t - delay, linearly interpolated between the samples received, so
    the delay acts continuously rather than in whole steps (a fitted delay is not quantised
    to the step). Before any history exists it holds the first command: a model re-anchored
    mid-flight has been receiving commands all along, not zeros."""

    def __init__(self, delay_s: float):
        self.delay_s = delay_s
        self.reset()

    def reset(self) -> None:
        self._buf: deque[tuple[float, PilotCommand]] = deque()
        self._t = 0.0

    def apply(self, cmd: PilotCommand, dt: float) -> PilotCommand:
        self._t += dt
        buf = self._buf
        buf.append((self._t, cmd))
        tq = self._t - self.delay_s
        while len(buf) > 1 and buf[1][0] <= tq + 1e-12:
            buf.popleft()
        t0, c0 = buf[0]
        if tq <= t0 + 1e-12 or len(buf) == 1:
            return c0
        t1, c1 = buf[1]
        w = (tq - t0) / (t1 - t0)
        return PilotCommand(*(a + w * (b - a) for a, b in zip(c0, c1)))


class _ThrustLag(CommandFilter):
    def __init__(self, tau_s: float):
        self.tau_s = tau_s
        self.reset()

    def reset(self) -> None:
        self._y: float | None = None

    def apply(self, cmd: PilotCommand, dt: float) -> PilotCommand:
        u = cmd.thrust_norm
        if self._y is None:
            self._y = u
        else:  # exact discretisation of dy/dt = (u - y)/τ for a held u
            self._y = u + (self._y - u) * math.exp(-dt / self.tau_s)
        return cmd._replace(thrust_norm=self._y)


class _Stateless(CommandFilter):
    def __init__(self, fn):
        self._fn = fn

    def apply(self, cmd: PilotCommand, dt: float) -> PilotCommand:
        return self._fn(cmd)


class _BatterySag(CommandFilter):
    def __init__(self, k: float):
        self.k = k
        self.reset()

    def reset(self) -> None:
        self.used_s = 0.0  # ∫ thrust_norm dt: full-throttle seconds, proportional to charge used

    def apply(self, cmd: PilotCommand, dt: float) -> PilotCommand:
        scale = max(1.0 - self.k * self.used_s, 0.0)
        self.used_s += max(cmd.thrust_norm, 0.0) * dt
        return cmd._replace(thrust_norm=cmd.thrust_norm * scale)


@dataclass(frozen=True)
class CommandDelay(Effect):
    delay_s: float = 0.0
    NAME: ClassVar[str] = "delay"
    READING: ClassVar[str] = "transport delay between command and response (radio, sensor, estimator latency)"
    PARAMS: ClassVar[dict[str, ParamSpec]] = {"delay_s": ParamSpec("s", 0.0, 0.5, "pure delay")}
    MAIN: ClassVar[str] = "delay_s"
    TYPICAL: ClassVar[dict[str, float]] = {"delay_s": 0.05}
    ACTS_ON: ClassVar[tuple[str, ...]] = ("roll_rad", "pitch_rad", "yaw_rate_rad_s", "az_ned_m_s2")

    def make_filter(self) -> CommandFilter | None:
        return _Delay(self.delay_s) if self.delay_s > 0.0 else None


@dataclass(frozen=True)
class ThrustLag(Effect):
    tau_s: float = 0.0
    NAME: ClassVar[str] = "thrust_lag"
    READING: ClassVar[str] = "first-order motor/ESC lag between thrust command and thrust"
    PARAMS: ClassVar[dict[str, ParamSpec]] = {"tau_s": ParamSpec("s", 0.002, 0.3, "time constant")}
    MAIN: ClassVar[str] = "tau_s"
    TYPICAL: ClassVar[dict[str, float]] = {"tau_s": 0.04}
    ACTS_ON: ClassVar[tuple[str, ...]] = ("az_ned_m_s2",)

    def make_filter(self) -> CommandFilter | None:
        return _ThrustLag(self.tau_s) if self.tau_s > 0.0 else None


@dataclass(frozen=True)
class ThrustCurve(Effect):
    expo: float = 0.0
    NAME: ClassVar[str] = "thrust_curve"
    READING: ClassVar[str] = "non-linear throttle-to-thrust map, T ∝ (1-e)x + e x² (ArduPilot MOT_THST_EXPO)"
    PARAMS: ClassVar[dict[str, ParamSpec]] = {"expo": ParamSpec("1", -1.0, 1.0, "curve expo e")}
    MAIN: ClassVar[str] = "expo"
    TYPICAL: ClassVar[dict[str, float]] = {"expo": 0.3}
    ACTS_ON: ClassVar[tuple[str, ...]] = ("az_ned_m_s2",)

    def make_filter(self) -> CommandFilter | None:
        e = self.expo

        def curve(cmd: PilotCommand) -> PilotCommand:
            x = min(max(cmd.thrust_norm, 0.0), 1.0)
            return cmd._replace(thrust_norm=(1.0 - e) * x + e * x * x)

        return _Stateless(curve) if e != 0.0 else None


@dataclass(frozen=True)
class BatterySag(Effect):
    k_sag_1_s: float = 0.0
    NAME: ClassVar[str] = "battery_sag"
    READING: ClassVar[str] = "thrust falls as the battery discharges: scale 1 - k ∫thrust dt"
    PARAMS: ClassVar[dict[str, ParamSpec]] = {
        "k_sag_1_s": ParamSpec("1/s", 0.0, 0.01, "thrust loss per full-throttle second")}
    MAIN: ClassVar[str] = "k_sag_1_s"
    TYPICAL: ClassVar[dict[str, float]] = {"k_sag_1_s": 0.002}
    ACTS_ON: ClassVar[tuple[str, ...]] = ("az_ned_m_s2",)

    def make_filter(self) -> CommandFilter | None:
        return _BatterySag(self.k_sag_1_s) if self.k_sag_1_s > 0.0 else None


EFFECTS: dict[str, type[Effect]] = {
    cls.NAME: cls
    for cls in (LinearDrag, QuadraticDrag, GroundEffect, ThrustLag, BatterySag, Wind, ThrustCurve,
                AttitudeBias, CommandDelay)
}


def effect_from_fields(fl: Fields) -> Effect:
    name = fl.get_str("name", choices=EFFECTS)
    cls = EFFECTS[name]
    pf = fl.get_mapping("params")
    kw = {}
    for f in fields(cls):
        spec = cls.PARAMS[f.name]
        kw[f.name] = pf.get_float(f.name, f.default)
        if not spec.lo - 1e-12 <= kw[f.name] <= spec.hi + 1e-12 and f.name not in cls.FIXED:
            raise pf.error(f.name, f"= {kw[f.name]!r} {spec.unit} is outside the plausible range "
                           f"[{spec.lo}, {spec.hi}] for {name}")
    pf.done()
    fl.done()
    return cls(**kw)


def effects_from_list(items: Any, source: str, key: str = "effects") -> tuple[Effect, ...]:
    if not isinstance(items, list):
        raise SchemaError(f"{source}: '{key}' must be a list of effects")
    return tuple(effect_from_fields(Fields(it, source, f"{key}[{i}]")) for i, it in enumerate(items))


# ---------------------------------------------------------------- applying a set of effects

class EffectSet:
    """The effects of one model instance: force hooks (pure) and command filters (stateful)."""

    def __init__(self, effects: tuple[Effect, ...] = ()):
        self.effects = tuple(effects)
        self.force_effects = tuple(e for e in self.effects if e.has_force)
        self.reset()

    def reset(self) -> None:
        self.filters = [f for f in (e.make_filter() for e in self.effects) if f is not None]

    def filter_command(self, cmd: PilotCommand, dt: float) -> PilotCommand:
        for f in self.filters:
            cmd = f.apply(cmd, dt)
        return cmd

    def to_list(self) -> list[dict[str, Any]]:
        return [e.to_dict() for e in self.effects]


def apply_forces(effects: tuple[Effect, ...], ctx: EffectContext) -> tuple[float, frames.Vec3]:
    """(thrust scale, extra world acceleration) of force effects at ctx. The thrust scale is
    applied first, so force effects see the scaled thrust."""
    scale = 1.0
    for e in effects:
        scale *= e.thrust_scale(ctx)
    if scale != 1.0:
        ctx = ctx._replace(thrust_acc_m_s2=ctx.thrust_acc_m_s2 * scale)
    ax = ay = az = 0.0
    for e in effects:
        a = e.accel_ned(ctx)
        ax += a[0]
        ay += a[1]
        az += a[2]
    return scale, (ax, ay, az)
