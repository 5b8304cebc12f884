"""Position controller (thesis eq. 14-16), for any VehicleModel.

Outer loop X, Y (NED): PIDs give horizontal accelerations, turned into roll/pitch references
in the heading frame (rotated by ψ). Inner loop Z: a PID gives the vertical acceleration and
    thrust = hover_thrust_norm (g - a_down) / (g cφ cθ)
which is eq. 16, U1 = m (g - a_down) / (cφ cθ), written with the model's hover thrust
(ArduPilot's MOT_THST_HOVER) instead of its mass, so it flies identified models too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from models import frames
from models.pid import Pid, PidGains
from models.schema import Fields
from models.vehicle import GRAVITY_M_S2, PilotCommand, VehicleState

NAN = float("nan")


class PositionTarget(NamedTuple):
    """NaN in a position axis = velocity control on that axis; NaN yaw = hold none (rate only)."""

    pos_ned_m: frames.Vec3 = (NAN, NAN, NAN)
    vel_ned_m_s: frames.Vec3 = (0.0, 0.0, 0.0)  # feed-forward / velocity setpoint
    yaw_rad: float = NAN
    yaw_rate_rad_s: float = 0.0


@dataclass(frozen=True)
class PositionGains:
    # ωn ≈ 1.5 rad/s, ζ ≈ 0.9 horizontally; ωn ≈ 2.2, ζ ≈ 1 vertically; slow integrators trim
    # hover-thrust and attitude-bias errors. Checked by tests/test_controllers.py.
    xy: PidGains = PidGains(kp=2.2, ki=0.3, kd=2.8, i_limit=3.0, out_limit=8.0)
    z: PidGains = PidGains(kp=5.0, ki=1.0, kd=4.5, i_limit=3.0, out_limit=6.0)
    yaw_kp: float = 2.0  # 1/s, heading error -> yaw-rate reference
    yaw_rate_max_rad_s: float = math.radians(90.0)
    tilt_max_rad: float = math.radians(30.0)
    speed_max_m_s: float = 5.0  # limits the velocity the position loop asks for
    i_speed_zone_m_s: float = 0.05  # integrators run only below this relative speed

    def to_dict(self) -> dict:
        return {"xy": self.xy.to_dict(), "z": self.z.to_dict(), "yaw_kp": self.yaw_kp,
                "yaw_rate_max_rad_s": self.yaw_rate_max_rad_s, "tilt_max_rad": self.tilt_max_rad,
                "speed_max_m_s": self.speed_max_m_s, "i_speed_zone_m_s": self.i_speed_zone_m_s}

    @classmethod
    def from_fields(cls, fl: Fields) -> "PositionGains":
        d = cls()
        g = cls(
            xy=PidGains.from_fields(fl.get_mapping("xy")),
            z=PidGains.from_fields(fl.get_mapping("z")),
            yaw_kp=fl.get_float("yaw_kp", d.yaw_kp, min=0.0),
            yaw_rate_max_rad_s=fl.get_float("yaw_rate_max_rad_s", d.yaw_rate_max_rad_s, positive=True),
            tilt_max_rad=fl.get_float("tilt_max_rad", d.tilt_max_rad, positive=True, max=math.pi / 2),
            speed_max_m_s=fl.get_float("speed_max_m_s", d.speed_max_m_s, positive=True),
            i_speed_zone_m_s=fl.get_float("i_speed_zone_m_s", d.i_speed_zone_m_s, positive=True),
        )
        fl.done()
        return g


class PositionController:
    def __init__(self, gains: PositionGains | None = None, gravity_m_s2: float = GRAVITY_M_S2):
        self.g = gains or PositionGains()
        self.gravity = gravity_m_s2
        self.x, self.y, self.z = Pid(self.g.xy), Pid(self.g.xy), Pid(self.g.z)
        # per-tick constants of the gains (frozen), computed once with the same expressions
        self._e_max_xy, self._e_max_z = (self.g.speed_max_m_s * max(gn.kd, 1e-9) / gn.kp if gn.kp > 0.0 else None
                                         for gn in (self.g.xy, self.g.z))
        self._a_h_max = gravity_m_s2 * math.tan(self.g.tilt_max_rad)  # the total tilt, not each axis, is limited
        self._i_zone = self.g.i_speed_zone_m_s

    def reset(self) -> None:
        for pid in (self.x, self.y, self.z):
            pid.reset()

    def _axis(self, pid: Pid, e_max: float | None, ref: float, pos: float, vel: float, vel_ref: float,
              dt: float) -> float:
        # min/max are spelled out as conditionals on this per-tick path: max(a, b) is
        # `b if b > a else a`, min(a, b) is `b if b < a else a` (the same result, NaN and ±0
        # included, without the builtin calls).
        if ref != ref:  # NaN: velocity control, P on velocity with the damping gain
            pid.reset()
            u = pid.g.kd * (vel_ref - vel)
            lim = pid.g.out_limit
            u = u if u < lim else lim  # max(-lim, min(lim, u))
            return u if u > -lim else -lim
        # Clamp the error so the PD's steady cruise speed (kp e / kd) stays <= speed_max
        # (e_max = speed_max kd / kp of the axis' gains; None without P).
        if e_max is not None:
            e = ref - pos
            e = e if e < e_max else e_max  # max(-e_max, min(e_max, e))
            ref = pos + (e if e > -e_max else -e_max)
        # Derivative on the measurement, relative to the feed-forward velocity. Integrate only
        # near steady state (slow relative motion), so a steady disturbance (wind, hover-thrust
        # error) is trimmed out while a long move does not wind the integrator up.
        rel = vel - vel_ref
        return pid.update(ref, pos, dt, rel, abs(rel) < self._i_zone)

    def update(self, state: VehicleState, target: PositionTarget, hover_thrust_norm: float,
               dt: float) -> PilotCommand:
        g, grav = self.g, self.gravity
        pn, pe, pd = state.pos_ned_m
        vn, ve, vd = state.vel_ned_m_s
        rn, re, rd = target.pos_ned_m
        fn, fe, fd = target.vel_ned_m_s
        fn, fe, fd = (fn if fn == fn else 0.0), (fe if fe == fe else 0.0), (fd if fd == fd else 0.0)
        roll, pitch, yaw = frames.euler_from_quat(state.q_wxyz)
        a_n = self._axis(self.x, self._e_max_xy, rn, pn, vn, fn, dt)
        a_e = self._axis(self.y, self._e_max_xy, re, pe, ve, fe, dt)
        a_d = self._axis(self.z, self._e_max_z, rd, pd, vd, fd, dt)
        # eq. 14 in NED/FRD: forward accel = -g tanθ, rightward accel = g tanφ / cosθ
        cy, sy = math.cos(yaw), math.sin(yaw)
        a_fwd = a_n * cy + a_e * sy
        a_right = -a_n * sy + a_e * cy
        a_h_max = self._a_h_max
        a_h = math.hypot(a_fwd, a_right)
        if a_h > a_h_max:
            a_fwd, a_right = a_fwd * a_h_max / a_h, a_right * a_h_max / a_h
        pitch_ref = math.atan2(-a_fwd, grav)
        roll_ref = math.atan2(a_right * math.cos(pitch_ref), grav)
        # eq. 16 with tilt compensation, on the measured attitude
        tilt = math.cos(roll) * math.cos(pitch)
        tilt = 0.5 if 0.5 > tilt else tilt  # max(tilt, 0.5), as in _axis
        thrust = hover_thrust_norm * (grav - a_d) / (grav * tilt)
        thrust = 0.0 if 0.0 > thrust else thrust  # min(max(thrust, 0.0), 1.0)
        thrust = 1.0 if 1.0 < thrust else thrust
        yaw_rate = target.yaw_rate_rad_s if target.yaw_rate_rad_s == target.yaw_rate_rad_s else 0.0
        if target.yaw_rad == target.yaw_rad:
            yaw_rate += g.yaw_kp * frames.wrap_pi(target.yaw_rad - yaw)
        lim = g.yaw_rate_max_rad_s
        yaw_rate = yaw_rate if yaw_rate < lim else lim  # max(-lim, min(lim, yaw_rate))
        yaw_rate = yaw_rate if yaw_rate > -lim else -lim
        return PilotCommand(roll_ref, pitch_ref, yaw_rate, thrust)
