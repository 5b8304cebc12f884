"""A flight as fixed-rate arrays, and a model simulated on its commands.

`flight_data(log)` turns any FlightLog into `FlightData`: commands, the measured responses
the workflow compares (roll, pitch, yaw rate, NED acceleration) and the measured state used
to re-anchor the model (position, velocity, attitude, body rates). Missing pieces are
derived where physics allows (acceleration from the accelerometer and attitude, yaw rate
from body rates) and otherwise NaN, so the effects that need them report "not identifiable"
instead of failing.

`simulate(model, data, effects, window_s)` runs the model on the measured commands, reset
to the measured state at the start of every window (free run: window_s = inf). Re-anchoring
keeps open-loop drift (a model flown without the pilot's feedback wanders off) from hiding
the structure of the disagreement. Command-side effects (delay, lag, ...) run continuously
over the whole flight, across window boundaries: their state depends only on the commands,
which are known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ground import derived
from ground.flightlog import FlightLog, MissingSignals, Series
from ground.input_options import DEFAULT_MAX_GAP_S, InputOptions
from ground.names import COMMANDS, SUBSYSTEMS  # noqa: F401  (COMMANDS: the workflow imports it from here)
from models import frames
from models.augmented import EffectOverlay, reanchor
from models.effects import Effect, EffectSet
from models.vehicle import GRAVITY_M_S2, PilotCommand, VehicleState

# The compared signals, in this order everywhere (residual arrays are (n, 6)).
SIGNALS = ("roll_rad", "pitch_rad", "yaw_rate_rad_s", "ax_ned_m_s2", "ay_ned_m_s2", "az_ned_m_s2")
# Common currency for mixing signals: 0.01 rad of tilt error tilts the thrust by ~0.1 m/s²
# of horizontal acceleration, so the scales are physically comparable (thesis-level RMSEs).
SCALE = np.array([0.01, 0.01, 0.05, 0.1, 0.1, 0.1])
UNITS = ("rad", "rad", "rad/s", "m/s²", "m/s²", "m/s²")


@dataclass
class FlightData:
    """One flight on a uniform grid; `seg` numbers contiguous pieces (no window crosses one)."""

    t_s: np.ndarray  # (n,)
    cmd: np.ndarray  # (n, 4) COMMANDS, held over [t_k, t_k+1)
    meas: np.ndarray  # (n, 6) SIGNALS
    pos_ned_m: np.ndarray  # (n, 3), NaN where unknown
    vel_ned_m_s: np.ndarray  # (n, 3), NaN where unknown
    euler_rad: np.ndarray  # (n, 3)
    omega_frd_rad_s: np.ndarray  # (n, 3)
    seg: np.ndarray  # (n,) int
    ground_z_ned_m: float = 0.0  # where the ground is (height above ground = ground_z - z)
    ground_known: bool = True  # False: the lowest point of the flight was taken as the ground
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def dt_s(self) -> float:
        return float(np.median(np.diff(self.t_s))) if len(self) > 1 else 0.0

    @property
    def q_wxyz(self) -> np.ndarray:
        return frames.quat_from_euler_array(self.euler_rad)

    @property
    def height_m(self) -> np.ndarray:
        return self.ground_z_ned_m - self.pos_ned_m[:, 2]

    @property
    def has_velocity(self) -> bool:
        return bool(np.isfinite(self.vel_ned_m_s).all())

    @property
    def has_height(self) -> bool:
        return bool(np.isfinite(self.pos_ned_m[:, 2]).all())

    def take(self, idx: np.ndarray) -> "FlightData":
        """The samples idx (sorted); a jump in idx starts a new segment."""
        idx = np.asarray(idx)
        seg = self.seg[idx].copy()
        if idx.size > 1:
            seg = np.concatenate([[0], np.cumsum((np.diff(idx) != 1) | (np.diff(self.seg[idx]) != 0))])
        return FlightData(self.t_s[idx], self.cmd[idx], self.meas[idx], self.pos_ned_m[idx], self.vel_ned_m_s[idx],
                          self.euler_rad[idx], self.omega_frd_rad_s[idx], seg, self.ground_z_ned_m,
                          self.ground_known, dict(self.meta))


def flight_data(log: FlightLog, rate_hz: float | None = None, max_gap_s: float = DEFAULT_MAX_GAP_S,
                min_segment_s: float = 3.0, airborne_only: bool = True,
                opts: InputOptions | None = None) -> FlightData:
    """FlightLog -> FlightData through the shared loader (ground.flight_select.segments:
    rebased time, airborne from the landed state or the data, accelerometer bias and
    anti-alias, one resampler). `opts` (the shared input options) overrides the keyword
    arguments; default rate: the log's own if uniform, else ground.input_options'."""
    from ground.flight_select import FlightError, rebase, segments

    notes = {}
    if "yaw_rate_ref_rad_s" not in log.series and "yaw_rate_rad_s" in log.series:
        # a log without a yaw-rate reference (a Crazyflie flown in attitude mode with yaw held)
        # has its measured yaw rate fed to the model as the reference: heading is then not
        # judged (the yaw-rate residual is the model's tracking only), translation still is
        yr = log.series["yaw_rate_rad_s"]
        log = FlightLog({**log.series, "yaw_rate_ref_rad_s": Series(yr.t_s, yr.v)}, log.segments, dict(log.meta))
        notes["yaw_rate_ref"] = "not in the log: the measured yaw rate is used as the reference"
    log.require(COMMANDS + ("roll_rad", "pitch_rad"), "the discrepancy workflow")
    have = set(log.series)
    if not ({"ax_ned_m_s2", "ay_ned_m_s2", "az_ned_m_s2"} <= have
            or {"fx_frd_m_s2", "fy_frd_m_s2", "fz_frd_m_s2"} <= have):
        raise MissingSignals(f"{log.meta.get('source', 'log')}: the discrepancy workflow needs accelerations "
                             "(ax/ay/az NED or the accelerometer fx/fy/fz)")
    if opts is None:
        opts = InputOptions(rate_hz=rate_hz, airborne=airborne_only, max_gap_s=max_gap_s, min_duration_s=min_segment_s)
    log = rebase(log)
    try:
        segs = segments(log, opts)
    except FlightError as e:
        raise MissingSignals(str(e)) from None
    names = list(segs[0].cols)
    pieces = [(u.t_s, u.cols) for u in segs]
    t = np.concatenate([p[0] for p in pieces])
    seg = np.concatenate([np.full(len(p[0]), i) for i, p in enumerate(pieces)])
    col = {n: np.concatenate([p[1][n] for p in pieces]) for n in names}
    n = t.size
    nan = np.full(n, np.nan)
    euler = np.stack([col["roll_rad"], col["pitch_rad"], col.get("yaw_rad", np.zeros(n))], axis=1)
    if {"p_rad_s", "q_rad_s", "r_rad_s"} <= have:
        omega = np.stack([col["p_rad_s"], col["q_rad_s"], col["r_rad_s"]], axis=1)
    else:
        omega = np.zeros((n, 3))
    if "yaw_rate_rad_s" in col:
        yaw_rate = col["yaw_rate_rad_s"]
    elif "r_rad_s" in col:
        yaw_rate = derived.euler_yaw_rate(euler[:, 0], euler[:, 1], *omega.T)
    else:
        yaw_rate = derived.yaw_rate_from_yaw(t, euler[:, 2])
    if {"ax_ned_m_s2", "ay_ned_m_s2", "az_ned_m_s2"} <= set(col):
        acc = np.stack([col["ax_ned_m_s2"], col["ay_ned_m_s2"], col["az_ned_m_s2"]], axis=1)
    else:  # kinematic acceleration from the accelerometer: a = R f + g e_z
        f = np.stack([col["fx_frd_m_s2"], col["fy_frd_m_s2"], col["fz_frd_m_s2"]], axis=1)
        acc = derived.accel_ned_from_specific_force(euler, f)
    pos = np.stack([col.get(k, nan) for k in ("x_ned_m", "y_ned_m", "z_ned_m")], axis=1)
    vel = np.stack([col.get(k, nan) for k in ("vx_ned_m_s", "vy_ned_m_s", "vz_ned_m_s")], axis=1)
    meas = np.column_stack([euler[:, 0], euler[:, 1], yaw_rate, acc])
    cmd = np.stack([col[c] for c in COMMANDS], axis=1)
    ground, known = ground_level(log)
    return FlightData(t, cmd, meas, pos, vel, euler, omega, seg, ground, known,
                      {"source": log.meta.get("source", "log"), "rate_hz": float(segs[0].meta["rate_hz"]),
                       "input": segs[0].meta.get("input"), **notes})


def ground_level(log: FlightLog) -> tuple[float, bool]:
    """(ground z NED [m], known). Known when the reader states it; otherwise assumed: the local
    NED origin when the whole log stays above it (autopilots set the local origin where the
    estimator started, on the ground before take-off: PX4 and ArduPilot LOCAL_POSITION_NED),
    else the lowest point the log reaches (a log that starts or ends on the ground)."""
    if "ground_z_ned_m" in log.meta:
        return float(log.meta["ground_z_ned_m"]), True
    if "z_ned_m" not in log.series or not np.isfinite(log.series["z_ned_m"].v).any():
        return 0.0, False
    lowest = float(np.nanmax(log.series["z_ned_m"].v))
    return (0.0 if lowest < 0.0 else lowest), False


# ------------------------------------------------------------------ simulation


@dataclass
class Prediction:
    out: np.ndarray  # (n, 6) SIGNALS as the model predicts them
    thrust_acc_m_s2: np.ndarray  # (n,) the model's collective thrust / mass
    vel_ned_m_s: np.ndarray  # (n, 3)
    valid: np.ndarray  # (n,) bool: not in a window's settling time
    window: np.ndarray  # (n,) int: window number
    window_start: np.ndarray  # (n,) int: index of the window's anchor sample
    yaw_model_rad: np.ndarray  # (n,) the model's own heading
    acc_model_ned_m_s2: np.ndarray  # (n, 3) acceleration in the model's own heading (out[:, 3:] is
    #   the same turned to the measured heading)


def windows(data: FlightData, window_s: float) -> list[tuple[int, int]]:
    """[start, end) index ranges: fixed-length windows inside each segment."""
    out = []
    dt = data.dt_s
    per = len(data) if not math.isfinite(window_s) else max(2, int(round(window_s / dt)))
    bounds = np.flatnonzero(np.diff(data.seg) != 0) + 1
    for a, b in zip(np.concatenate([[0], bounds]), np.concatenate([bounds, [len(data)]])):
        for s in range(int(a), int(b), per):
            e = min(s + per, int(b))
            if e - s >= 2:
                out.append((s, e))
    return out


def _anchor(data: FlightData, k: int) -> VehicleState:
    pos = np.nan_to_num(data.pos_ned_m[k], nan=0.0)
    # heights relative to the model's ground plane (z = 0); unknown height: well clear of it
    z = pos[2] - data.ground_z_ned_m if np.isfinite(data.pos_ned_m[k, 2]) else -10.0
    vel = np.nan_to_num(data.vel_ned_m_s[k], nan=0.0)
    q = frames.quat_from_euler(*(float(a) for a in data.euler_rad[k]))
    acc = data.meas[k, 3:6]
    f_ned = (acc[0], acc[1], acc[2] - GRAVITY_M_S2)
    return VehicleState(pos_ned_m=(float(pos[0]), float(pos[1]), float(min(z, -1e-3))),
                        vel_ned_m_s=tuple(float(v) for v in vel), acc_ned_m_s2=tuple(float(a) for a in acc),
                        q_wxyz=q, omega_frd_rad_s=tuple(float(w) for w in data.omega_frd_rad_s[k]),
                        specific_force_frd_m_s2=frames.quat_rotate_inv(q, f_ned), on_ground=False)


def split_effects(effects: tuple[Effect, ...]) -> tuple[tuple[Effect, ...], tuple[Effect, ...]]:
    """(force effects, command-side effects)."""
    force = tuple(e for e in effects if e.has_force)
    return force, tuple(e for e in effects if not e.has_force)


# After a full reset a first-order loop's mismatch decays as exp(-(t - Td)/Tp): below 2 % after
# Td + 4 Tp. A model that states no time constants (the physics vehicle's PID loops) gets
# DEFAULT_SETTLE_S.
SETTLE_TIME_CONSTANTS = 4.0
DEFAULT_SETTLE_S = 0.3


def settle_time(model) -> float:
    """How long after a full reset `model`'s internal state still remembers the reset: the
    slowest identified subsystem's Td + 4 Tp, or a GP-NARX's regressor history (lags + delay
    samples), whichever is longer; DEFAULT_SETTLE_S for a model that states neither."""
    from models.process import Fopdt

    cfg = getattr(getattr(model, "inner", model), "config", None)  # an EffectOverlay: its inner model
    if cfg is None or not hasattr(cfg, "subsystem"):
        return DEFAULT_SETTLE_S
    out = 0.0
    for sub in SUBSYSTEMS:
        s = cfg.subsystem(sub)
        if isinstance(s.pm, Fopdt):
            out = max(out, s.pm.td_s + SETTLE_TIME_CONSTANTS * s.pm.tp_s)
        if s.use == "gp" and s.gp is not None:
            out = max(out, (s.gp.lags + s.gp.delay) * s.gp_dt_s)
    return out if out > 0.0 else DEFAULT_SETTLE_S


def simulate(model, data: FlightData, effects: tuple[Effect, ...] = (), window_s: float = 1.0,
             max_step_s: float = 0.005, settle_s: float | None = None) -> Prediction:
    """Run `model` (any VehicleModel; with `with_effects` when force effects are given) on the
    flight's commands. Every window_s position, velocity and heading are re-anchored to the
    measurement
    (window_s = inf: free run); a full reset happens at each segment start, or at every window
    when the model cannot be re-anchored otherwise, and the settle_s after a full reset
    (default: the model's own, settle_time) are marked invalid (the model's internal state is
    still finding itself)."""
    if settle_s is None:
        settle_s = settle_time(model)
    force, filt = split_effects(tuple(effects))
    if force:
        model = model.with_effects(force) if hasattr(model, "with_effects") else EffectOverlay(model, force)
    n = len(data)
    dt = data.dt_s
    sub = max(1, int(math.ceil(dt / max_step_s - 1e-9)))
    h = dt / sub
    out = np.zeros((n, 6))
    a_t = np.zeros(n)
    vel = np.zeros((n, 3))
    yaw = np.zeros(n)
    valid = np.zeros(n, bool)
    win = np.zeros(n, int)
    wstart = np.zeros(n, int)
    settle = int(math.ceil(settle_s / dt))
    filters = EffectSet(filt)
    seg_prev = -1
    g = GRAVITY_M_S2
    reset_at = 0
    state = None
    for wi, (a, b) in enumerate(windows(data, window_s)):
        anchor = _anchor(data, a)
        if data.seg[a] != seg_prev or not reanchor(model, anchor.pos_ned_m, anchor.vel_ned_m_s,
                                                   float(data.euler_rad[a, 2])):
            if data.seg[a] != seg_prev:
                filters.reset()  # a new contiguous piece: the command history starts again
                seg_prev = data.seg[a]
            model.reset(anchor)
            reset_at = a
        state = model.state
        for k in range(a, b):
            out[k], a_t[k], vel[k], yaw[k] = _row(state, g)
            win[k], wstart[k] = wi, a
            # a model that has sunk onto the ground while the vehicle flew says nothing about
            # the flight (its contact logic levels and stops it): left out, not compared
            valid[k] = k - reset_at >= settle and not state.on_ground
            c = data.cmd[k]
            cmd = PilotCommand(float(c[0]), float(c[1]), float(c[2]), float(c[3]))
            for _ in range(sub):
                state = model.step(filters.filter_command(cmd, h) if filters.filters else cmd, h)
    # Heading is the integral of the yaw rate, which is compared on its own: express the
    # predicted horizontal acceleration in the measured heading, so that yaw drift within a
    # window does not masquerade as a horizontal force.
    c, s_ = np.cos(data.euler_rad[:, 2] - yaw), np.sin(data.euler_rad[:, 2] - yaw)
    acc_model = out[:, 3:6].copy()
    ax, ay = acc_model[:, 0], acc_model[:, 1]
    out[:, 3], out[:, 4] = c * ax - s_ * ay, s_ * ax + c * ay
    # Likewise roll and pitch are compared on their own: the predicted thrust is put along the
    # *measured* thrust axis, so the acceleration residual is the translational discrepancy
    # given the attitude flown (an attitude error of 0.01 rad alone would tilt the thrust by
    # ~0.1 m/s² and bury every force effect of a small vehicle under it). The candidates'
    # linearisation (candidates.delta) works at the measured attitude too.
    out[:, 3:6] += thrust_axis_swap(data.euler_rad, out[:, 0:2], a_t)
    return Prediction(out, a_t, vel, valid, win, wstart, yaw, acc_model)


def thrust_axis_swap(euler_meas_rad: np.ndarray, rp_model_rad: np.ndarray, thrust_acc_m_s2: np.ndarray) -> np.ndarray:
    """(n, 3) NED change of the thrust acceleration when the model's roll/pitch (in the
    measured heading) is replaced by the measured one: (R_meas - R_model) (0, 0, -a_t)."""
    e_model = np.column_stack([rp_model_rad, euler_meas_rad[:, 2]])
    z_meas = frames.rot_from_euler_array(euler_meas_rad)[:, :, 2]
    z_model = frames.rot_from_euler_array(e_model)[:, :, 2]
    return -(z_meas - z_model) * thrust_acc_m_s2[:, None]


def _row(s: VehicleState, g: float):
    roll, pitch, yaw = s.euler_rad
    ax, ay, az = s.acc_ned_m_s2
    f_body = frames.quat_rotate_inv(s.q_wxyz, (ax, ay, az - g))
    return (roll, pitch, s.euler_rates_rad_s[2], ax, ay, az), -f_body[2], s.vel_ned_m_s, yaw


def residual(data: FlightData, pred: Prediction) -> np.ndarray:
    """measured - predicted, (n, 6); attitude differences wrapped to ±π."""
    r = data.meas - pred.out
    r[:, :2] = frames.wrap_pi_array(r[:, :2])
    return r
