"""Truth plant: 6-DOF Newton-Euler quadrotor (thesis §II), world NED, body FRD.

    ṗ = v,  m v̇ = R(q) (0, 0, -T) + m g e_z,  q̇ = ½ q ⊗ (0, ω),
    I ω̇ = τ - ω × I ω,  Ω̇_i = (Ω_cmd,i - Ω_i) / τ_motor

`step` is pure: one RK4 step, quaternion renormalised, then ground contact. The state is a
flat NamedTuple of floats; this is the emulator's hot path, where plain floats beat numpy.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from models import frames
from models.effects import Effect, EffectContext, apply_forces
from models.quad_params import QuadParams


class PlantState(NamedTuple):
    pos_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    q_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)  # body FRD -> NED
    omega_frd_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotor_rad_s: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


# Ground plane at z_ned = 0 (local origin on the ground); positive z is below it.
GROUND_Z_NED_M = 0.0


def _deriv(s: tuple[float, ...], wc: tuple[float, float, float, float], c: tuple,
           effects: tuple[Effect, ...] = ()) -> tuple[float, ...]:
    """The state derivative; c: QuadParams.rigid_body_terms (computed once per params)."""
    x, y, z, vx, vy, vz, qw, qx, qy, qz, wp, wq, wr, w1, w2, w3, w4 = s
    b, bl, mass, grav, ixx, iyy, izz, izz_iyy, ixx_izz, iyy_ixx, d, inv_tau = c
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    a_t = b * (s1 + s2 + s3 + s4) / mass
    ex = ey = ez = 0.0
    if effects:  # hidden physical effects (models/effects.py); none in the plain plant
        ctx = EffectContext((x, y, z), (vx, vy, vz), (qw, qx, qy, qz), a_t)
        scale, (ex, ey, ez) = apply_forces(effects, ctx)
        a_t *= scale
    if inv_tau is not None:
        c1, c2, c3, c4 = wc
        dm1, dm2, dm3, dm4 = (c1 - w1) * inv_tau, (c2 - w2) * inv_tau, (c3 - w3) * inv_tau, (c4 - w4) * inv_tau
    else:
        dm1 = dm2 = dm3 = dm4 = 0.0
    return (
        vx, vy, vz,
        # R(q) (0, 0, -a_t): minus a_t times the third column of R.
        -a_t * 2.0 * (qx * qz + qw * qy) + ex,
        -a_t * 2.0 * (qy * qz - qw * qx) + ey,
        -a_t * (1.0 - 2.0 * (qx * qx + qy * qy)) + grav + ez,
        0.5 * (-qx * wp - qy * wq - qz * wr),
        0.5 * (qw * wp + qy * wr - qz * wq),
        0.5 * (qw * wq - qx * wr + qz * wp),
        0.5 * (qw * wr + qx * wq - qy * wp),
        (bl * (s4 - s2) - izz_iyy * wq * wr) / ixx,
        (bl * (s1 - s3) - ixx_izz * wr * wp) / iyy,
        (d * (s1 + s3 - s2 - s4) - iyy_ixx * wp * wq) / izz,
        dm1, dm2, dm3, dm4,
    )


def _stage(s: tuple[float, ...], k: tuple[float, ...], h: float) -> tuple[float, ...]:
    """s + h k, per component (written out: a comprehension over zip costs twice as much)."""
    x, y, z, vx, vy, vz, qw, qx, qy, qz, wp, wq, wr, w1, w2, w3, w4 = s
    dx, dy, dz, dvx, dvy, dvz, dqw, dqx, dqy, dqz, dwp, dwq, dwr, dw1, dw2, dw3, dw4 = k
    return (x + h * dx, y + h * dy, z + h * dz, vx + h * dvx, vy + h * dvy, vz + h * dvz,
            qw + h * dqw, qx + h * dqx, qy + h * dqy, qz + h * dqz, wp + h * dwp, wq + h * dwq, wr + h * dwr,
            w1 + h * dw1, w2 + h * dw2, w3 + h * dw3, w4 + h * dw4)


def _rk4_sum(s0: tuple[float, ...], k1: tuple[float, ...], k2: tuple[float, ...], k3: tuple[float, ...],
             k4: tuple[float, ...], h6: float) -> tuple[float, ...]:
    """s0 + h/6 (k1 + 2 (k2 + k3) + k4), per component (written out, as _stage)."""
    return (
        s0[0] + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        s0[1] + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        s0[2] + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
        s0[3] + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
        s0[4] + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
        s0[5] + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
        s0[6] + h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]),
        s0[7] + h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
        s0[8] + h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8]),
        s0[9] + h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9]),
        s0[10] + h6 * (k1[10] + 2.0 * (k2[10] + k3[10]) + k4[10]),
        s0[11] + h6 * (k1[11] + 2.0 * (k2[11] + k3[11]) + k4[11]),
        s0[12] + h6 * (k1[12] + 2.0 * (k2[12] + k3[12]) + k4[12]),
        s0[13] + h6 * (k1[13] + 2.0 * (k2[13] + k3[13]) + k4[13]),
        s0[14] + h6 * (k1[14] + 2.0 * (k2[14] + k3[14]) + k4[14]),
        s0[15] + h6 * (k1[15] + 2.0 * (k2[15] + k3[15]) + k4[15]),
        s0[16] + h6 * (k1[16] + 2.0 * (k2[16] + k3[16]) + k4[16]),
    )


def clip_rotor_command(cmd: tuple[float, ...], p: QuadParams) -> tuple[float, float, float, float]:
    lo, hi = p.rotor_speed_min_rad_s, p.rotor_speed_max_rad_s
    out = []
    for c in cmd:
        c = float(c)
        out.append(lo if not c > lo else hi if c > hi else c)  # NaN -> lo
    return tuple(out)  # type: ignore[return-value]


def step(state: PlantState, motor_cmd_rad_s: tuple[float, ...], p: QuadParams, dt: float,
         effects: tuple[Effect, ...] = ()) -> PlantState:
    """Advance the plant by dt [s] under commanded rotor speeds [rad/s] (clipped to limits).

    `effects`: force effects (drag, wind, ground effect, ...) acting inside the derivative."""
    wc = clip_rotor_command(motor_cmd_rad_s, p)
    c = p.rigid_body_terms
    s0 = (*state.pos_ned_m, *state.vel_ned_m_s, *state.q_wxyz, *state.omega_frd_rad_s, *state.rotor_rad_s)
    if c[-1] is None:  # no motor lag: the rotors are at their command
        s0 = s0[:13] + wc
    h2 = 0.5 * dt
    k1 = _deriv(s0, wc, c, effects)
    k2 = _deriv(_stage(s0, k1, h2), wc, c, effects)
    k3 = _deriv(_stage(s0, k2, h2), wc, c, effects)
    k4 = _deriv(_stage(s0, k3, dt), wc, c, effects)
    x, y, z, vx, vy, vz, qw, qx, qy, qz, wp, wq, wr, w1, w2, w3, w4 = _rk4_sum(s0, k1, k2, k3, k4, dt / 6.0)
    qn = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    new = PlantState((x, y, z), (vx, vy, vz), (qw / qn, qx / qn, qy / qn, qz / qn), (wp, wq, wr), (w1, w2, w3, w4))
    if z >= GROUND_Z_NED_M:
        new = _ground_contact(new, p)
    return new


def thrust_n(state: PlantState, p: QuadParams) -> float:
    """Collective rotor thrust (out of ground effect)."""
    return p.thrust_coeff_n_s2 * sum([w * w for w in state.rotor_rad_s])  # a list: cheaper than a generator


def resting_on_ground(state: PlantState, p: QuadParams, thrust: float | None = None) -> bool:
    """At the ground plane with thrust that cannot lift the vehicle (ground pushes back).

    thrust: thrust_n(state, p), when the caller has it already."""
    if state.pos_ned_m[2] < GROUND_Z_NED_M or state.vel_ned_m_s[2] < 0.0:
        return False
    return (thrust_n(state, p) if thrust is None else thrust) <= p.weight_n


def _ground_contact(s: PlantState, p: QuadParams) -> PlantState:
    """The ground is a rigid plane: no penetration, no sinking; friction holds a resting vehicle.

    With thrust below weight the vehicle sits level on its legs (yaw kept), at rest. With more
    thrust it keeps only upward vertical velocity, so it can take off.
    """
    x, y, _ = s.pos_ned_m
    if thrust_n(s, p) <= p.weight_n:
        level = frames.quat_from_euler(0.0, 0.0, frames.euler_from_quat(s.q_wxyz)[2])
        return PlantState((x, y, GROUND_Z_NED_M), (0.0, 0.0, 0.0), level, (0.0, 0.0, 0.0), s.rotor_rad_s)
    vx, vy, vz = s.vel_ned_m_s
    return s._replace(pos_ned_m=(x, y, GROUND_Z_NED_M), vel_ned_m_s=(vx, vy, min(vz, 0.0)))


def acceleration_ned(state: PlantState, p: QuadParams, effects: tuple[Effect, ...] = ()) -> tuple[float, float, float]:
    """Kinematic acceleration [m/s²] at this state (zero while resting on the ground)."""
    if resting_on_ground(state, p):
        return (0.0, 0.0, 0.0)
    return _free_acceleration_ned(state, p, effects)


def _free_acceleration_ned(state: PlantState, p: QuadParams, effects: tuple[Effect, ...]) -> tuple[float, float, float]:
    s = (*state.pos_ned_m, *state.vel_ned_m_s, *state.q_wxyz, *state.omega_frd_rad_s, *state.rotor_rad_s)
    d = _deriv(s, state.rotor_rad_s, p.rigid_body_terms, effects)
    return (d[3], d[4], d[5])


def snapshot_terms(state: PlantState, p: QuadParams,
                   effects: tuple[Effect, ...] = ()) -> tuple[tuple[float, float, float], float, bool]:
    """(acceleration_ned, thrust_n, resting_on_ground) of one state, each computed once: what a
    vehicle's per-tick snapshot reads."""
    thrust = thrust_n(state, p)
    resting = resting_on_ground(state, p, thrust)
    return ((0.0, 0.0, 0.0) if resting else _free_acceleration_ned(state, p, effects)), thrust, resting
