"""Identification and validation flights of the physics vehicle (the thesis's experiments).

The thesis flew four identification flights, one per subsystem, and a different validation
flight. Here the physics vehicle plays the real quad: a position controller holds it
airborne near a point, and an excitation signal is *added* to the command of the subsystem
being identified, so the pilot input is rich while the vehicle stays in the air (the slow
position loop barely disturbs the fast excitation). The validation flight excites all four
at once with different signals and seeds.

Samples are taken at `rate_hz` (100 Hz, motion-capture rate): row k holds the state at t_k
and the command held over [t_k, t_k+1) (zero-order hold, causal). The physics runs at
`physics_substeps` x that rate. Optional noise at motion-capture levels is added to the
recorded responses only, after the flight, from an injected Generator.

A flight comes back as a `FlightRecord`: arrays on its uniform grid, named and in the units
of ground.flightlog.SIGNALS. This module is part of the model layer and does not build
ground-side logs itself; `FlightLog.from_columns(*record)` makes one (NPZ, tools), and
ground.identify.uniform_from_log takes a record as it is.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import NamedTuple

import numpy as np

from models import signals
from models.physics_vehicle import PhysicsVehicle
from models.position import PositionController, PositionTarget
from models.vehicle import PilotCommand, VehicleState

SUBSYSTEMS = ("roll", "pitch", "yaw_rate", "thrust")
COMMAND_SIGNAL = {"roll": "roll_ref_rad", "pitch": "pitch_ref_rad", "yaw_rate": "yaw_rate_ref_rad_s",
                  "thrust": "thrust_ref_norm"}
# excitation amplitude per subsystem (rad, rad, rad/s, normalised thrust)
AMPLITUDE = {"roll": 0.2, "pitch": 0.2, "yaw_rate": 1.0, "thrust": 0.08}


@dataclass(frozen=True)
class NoiseSpec:
    """1-σ white noise per recorded group. `mocap()` gives motion-capture levels (Vicon-class
    pose, IMU-class rates and accelerations)."""

    angle_rad: float = 0.0
    rate_rad_s: float = 0.0
    pos_m: float = 0.0
    vel_m_s: float = 0.0
    acc_m_s2: float = 0.0
    thrust_n: float = 0.0

    @classmethod
    def mocap(cls) -> "NoiseSpec":
        return cls(angle_rad=0.003, rate_rad_s=0.01, pos_m=0.001, vel_m_s=0.01, acc_m_s2=0.05, thrust_n=0.05)

    @property
    def any(self) -> bool:
        return any(v > 0 for v in asdict(self).values())


NOISE_GROUP = {
    "roll_rad": "angle_rad", "pitch_rad": "angle_rad", "yaw_rad": "angle_rad",
    "p_rad_s": "rate_rad_s", "q_rad_s": "rate_rad_s", "r_rad_s": "rate_rad_s", "yaw_rate_rad_s": "rate_rad_s",
    "x_ned_m": "pos_m", "y_ned_m": "pos_m", "z_ned_m": "pos_m",
    "vx_ned_m_s": "vel_m_s", "vy_ned_m_s": "vel_m_s", "vz_ned_m_s": "vel_m_s",
    "ax_ned_m_s2": "acc_m_s2", "ay_ned_m_s2": "acc_m_s2", "az_ned_m_s2": "acc_m_s2",
    "fx_frd_m_s2": "acc_m_s2", "fy_frd_m_s2": "acc_m_s2", "fz_frd_m_s2": "acc_m_s2",
    "thrust_n": "thrust_n",
}


class FlightRecord(NamedTuple):
    """One flight on its uniform time grid: t_s (n,), columns {signal name: (n,)}, meta
    (source, rate_hz, subsystems, mass_kg, noise, ...). The fields are those of
    ground.flightlog.FlightLog.from_columns(t_s, columns, meta)."""

    t_s: np.ndarray
    columns: dict[str, np.ndarray]
    meta: dict


@dataclass(frozen=True)
class Experiment:
    name: str
    excitation: dict[str, np.ndarray]  # subsystem -> samples at rate_hz, added to the command
    rate_hz: float = 100.0
    subsystems: tuple[str, ...] = ()  # what the flight identifies (meta tag for `fit`)
    hold_ned_m: tuple[float, float, float] = (0.0, 0.0, -5.0)
    meta: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return min(len(v) for v in self.excitation.values())


def identification_excitation(subsystem: str, duration_s: float, rate_hz: float,
                              rng: np.random.Generator) -> np.ndarray:
    """Steps, doublets, PRBS, a chirp and smoothed random levels, one after the other."""
    a = AMPLITUDE[subsystem]
    part = duration_s / 5.0
    pieces = [
        signals.steps(part, rate_hz, a, hold_s=1.5),
        signals.doublets(part, rate_hz, a, width_s=0.4, gap_s=1.2),
        signals.prbs(part, rate_hz, a, min_hold_s=0.25, rng=rng),
        signals.chirp(part, rate_hz, a, 0.1, 3.0),
        signals.smoothed_random(part, rate_hz, a, hold_s=0.6, rng=rng),
    ]
    x = np.concatenate(pieces)
    n = int(round(duration_s * rate_hz))
    return np.pad(x, (0, max(0, n - len(x))))[:n]


def identification_experiment(subsystem: str, duration_s: float = 60.0, rate_hz: float = 100.0,
                              rng: np.random.Generator | None = None) -> Experiment:
    if subsystem not in SUBSYSTEMS:
        raise ValueError(f"unknown subsystem {subsystem!r}; one of {SUBSYSTEMS}")
    rng = rng if rng is not None else np.random.default_rng(0)
    return Experiment(f"ident_{subsystem}", {subsystem: identification_excitation(subsystem, duration_s, rate_hz, rng)},
                      rate_hz, (subsystem,))


def validation_experiment(duration_s: float = 60.0, rate_hz: float = 100.0,
                          rng: np.random.Generator | None = None) -> Experiment:
    """All four excited together: multisines on attitude, smoothed random on yaw rate and thrust."""
    rng = rng if rng is not None else np.random.default_rng(1)
    ex = {
        "roll": signals.multisine(duration_s, rate_hz, 0.7 * AMPLITUDE["roll"], 0.05, 2.0, 12, rng)
        + signals.smoothed_random(duration_s, rate_hz, 0.3 * AMPLITUDE["roll"], 1.1, rng),
        "pitch": signals.multisine(duration_s, rate_hz, 0.7 * AMPLITUDE["pitch"], 0.05, 2.0, 12, rng)
        + signals.smoothed_random(duration_s, rate_hz, 0.3 * AMPLITUDE["pitch"], 0.9, rng),
        "yaw_rate": signals.smoothed_random(duration_s, rate_hz, AMPLITUDE["yaw_rate"], 0.8, rng),
        "thrust": signals.smoothed_random(duration_s, rate_hz, AMPLITUDE["thrust"], 0.5, rng),
    }
    return Experiment("validation", ex, rate_hz, ())


def fly(exp: Experiment, vehicle: PhysicsVehicle | None = None, noise: NoiseSpec | None = None,
        rng: np.random.Generator | None = None, physics_substeps: int = 4) -> FlightRecord:
    """Fly the experiment from hover at `hold_ned_m`; returns its record at exp.rate_hz."""
    vehicle = vehicle or PhysicsVehicle()
    pc = PositionController()
    dt = 1.0 / exp.rate_hz
    hold = exp.hold_ned_m
    # yaw held by the position loop unless yaw rate is being excited
    target = PositionTarget(pos_ned_m=hold, yaw_rad=float("nan") if "yaw_rate" in exp.excitation else 0.0)
    state = vehicle.reset(VehicleState(pos_ned_m=hold, on_ground=False))
    n = exp.n
    cols: dict[str, np.ndarray] = {name: np.empty(n) for name in (*COMMAND_SIGNAL.values(), *NOISE_GROUP)}
    hover = vehicle.hover_thrust_norm
    for k in range(n):
        base = pc.update(state, target, hover, dt)
        ex = exp.excitation
        cmd = PilotCommand(
            base.roll_ref_rad + (ex["roll"][k] if "roll" in ex else 0.0),
            base.pitch_ref_rad + (ex["pitch"][k] if "pitch" in ex else 0.0),
            base.yaw_rate_ref_rad_s + (ex["yaw_rate"][k] if "yaw_rate" in ex else 0.0),
            min(max(base.thrust_norm + (ex["thrust"][k] if "thrust" in ex else 0.0), 0.0), 1.0),
        )
        record_sample(cols, k, cmd, state)
        for _ in range(physics_substeps):
            state = vehicle.step(cmd, dt / physics_substeps)
        if state.on_ground:
            raise RuntimeError(f"experiment {exp.name}: vehicle touched the ground at t={k * dt:.2f} s")
    if noise is not None and noise.any:
        add_noise(cols, noise, rng if rng is not None else np.random.default_rng(0))
    t = np.arange(n) * dt
    p = vehicle.params
    meta = {"source": f"synthetic:{exp.name}", "reader": "models.experiment", "rate_hz": exp.rate_hz,
            "subsystems": list(exp.subsystems), "mass_kg": p.mass_kg, "hover_thrust_norm": hover,
            "thrust_max_n": p.thrust_max_n, "noise": asdict(noise or NoiseSpec()),
            "frames": "world NED, body FRD", **exp.meta}
    return FlightRecord(t, cols, meta)


def add_noise(cols: dict[str, np.ndarray], noise: NoiseSpec, rng: np.random.Generator) -> None:
    """Add the white measurement noise of `noise` to the recorded columns, in place."""
    for name, group in NOISE_GROUP.items():
        sd = getattr(noise, group)
        if sd > 0:
            cols[name] = cols[name] + rng.normal(0.0, sd, len(cols[name]))


def record_sample(cols: dict[str, np.ndarray], k: int, cmd: PilotCommand, s: VehicleState) -> None:
    cols["roll_ref_rad"][k], cols["pitch_ref_rad"][k] = cmd.roll_ref_rad, cmd.pitch_ref_rad
    cols["yaw_rate_ref_rad_s"][k], cols["thrust_ref_norm"][k] = cmd.yaw_rate_ref_rad_s, cmd.thrust_norm
    roll, pitch, yaw = s.euler_rad
    cols["roll_rad"][k], cols["pitch_rad"][k], cols["yaw_rad"][k] = roll, pitch, yaw
    cols["p_rad_s"][k], cols["q_rad_s"][k], cols["r_rad_s"][k] = s.omega_frd_rad_s
    cols["yaw_rate_rad_s"][k] = s.euler_rates_rad_s[2]
    cols["x_ned_m"][k], cols["y_ned_m"][k], cols["z_ned_m"][k] = s.pos_ned_m
    cols["vx_ned_m_s"][k], cols["vy_ned_m_s"][k], cols["vz_ned_m_s"][k] = s.vel_ned_m_s
    cols["ax_ned_m_s2"][k], cols["ay_ned_m_s2"][k], cols["az_ned_m_s2"][k] = s.acc_ned_m_s2
    cols["fx_frd_m_s2"][k], cols["fy_frd_m_s2"][k], cols["fz_frd_m_s2"][k] = s.specific_force_frd_m_s2
    cols["thrust_n"][k] = s.thrust_n


def standard_flights(duration_s: float = 60.0, rate_hz: float = 100.0, noise: NoiseSpec | None = None,
                     seed: int = 0, vehicle_factory=PhysicsVehicle) -> dict[str, FlightRecord]:
    """Four identification flights (one per subsystem) and one validation flight."""
    rng = np.random.default_rng(seed)
    out = {}
    for sub in SUBSYSTEMS:
        exp = identification_experiment(sub, duration_s, rate_hz, rng)
        out[exp.name] = fly(exp, vehicle_factory(), noise, rng)
    exp = validation_experiment(duration_s, rate_hz, rng)
    out[exp.name] = fly(exp, vehicle_factory(), noise, rng)
    return out
