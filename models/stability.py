"""Stability controller (thesis eq. 12-13): (φ_ref, θ_ref, ψ̇_ref, thrust) -> (T, L, M, N).

Near hover φ̈ = L/Ixx, θ̈ = M/Iyy, ψ̈ = N/Izz, so each PID outputs an angular acceleration
and is scaled by the inertia. Derivative on the measurement: the Euler rates from the gyro.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from models import frames
from models.pid import Pid, PidGains
from models.quad_params import QuadParams
from models.schema import Fields
from models.vehicle import PilotCommand


@dataclass(frozen=True)
class StabilityGains:
    # Tuned on the default QuadParams (20 ms motor lag) for ζ ≈ 0.8, ωn ≈ 11 rad/s in roll and
    # pitch (10° step: 90 % in ~0.25 s, < 5 % overshoot) and a 0.1 s yaw-rate time constant;
    # tests/test_controllers.py checks the step responses.
    roll: PidGains = PidGains(kp=120.0, ki=10.0, kd=18.0, i_limit=20.0, out_limit=400.0)
    pitch: PidGains = PidGains(kp=120.0, ki=10.0, kd=18.0, i_limit=20.0, out_limit=400.0)
    yaw_rate: PidGains = PidGains(kp=10.0, ki=5.0, kd=0.0, i_limit=5.0, out_limit=30.0)
    tilt_max_rad: float = math.radians(45.0)  # reference clamp (ArduPilot ANGLE_MAX 45°)
    yaw_rate_max_rad_s: float = math.radians(200.0)

    def to_dict(self) -> dict:
        return {"roll": self.roll.to_dict(), "pitch": self.pitch.to_dict(), "yaw_rate": self.yaw_rate.to_dict(),
                "tilt_max_rad": self.tilt_max_rad, "yaw_rate_max_rad_s": self.yaw_rate_max_rad_s}

    @classmethod
    def from_fields(cls, fl: Fields) -> "StabilityGains":
        g = cls(
            roll=PidGains.from_fields(fl.get_mapping("roll")),
            pitch=PidGains.from_fields(fl.get_mapping("pitch")),
            yaw_rate=PidGains.from_fields(fl.get_mapping("yaw_rate")),
            tilt_max_rad=fl.get_float("tilt_max_rad", cls.tilt_max_rad, positive=True, max=math.pi / 2),
            yaw_rate_max_rad_s=fl.get_float("yaw_rate_max_rad_s", cls.yaw_rate_max_rad_s, positive=True),
        )
        fl.done()
        return g


def _clamp(v: float, lim: float) -> float:
    """Clamp to ±lim; NaN becomes 0 (a bad command must never reach the plant)."""
    return lim if v > lim else -lim if v < -lim else v if v == v else 0.0


class StabilityController:
    def __init__(self, params: QuadParams, gains: StabilityGains):
        self.p = params
        self.g = gains
        self.roll = Pid(gains.roll)
        self.pitch = Pid(gains.pitch)
        self.yaw_rate = Pid(gains.yaw_rate)

    def reset(self) -> None:
        self.roll.reset()
        self.pitch.reset()
        self.yaw_rate.reset()

    def update(self, cmd: PilotCommand, q_wxyz: frames.Quat, omega_frd_rad_s: frames.Vec3,
               dt: float, landed: bool = False) -> tuple[float, float, float, float]:
        """Returns (T [N], L, M, N [N m]). Landed: the legs hold the attitude, loops idle."""
        p, g = self.p, self.g
        u = cmd.thrust_norm
        if u == u:  # min(max(u, 0.0), 1.0) spelled out: the same result without two builtin calls
            u = 0.0 if 0.0 > u else u
            thrust = (1.0 if 1.0 < u else u) * p.thrust_max_n
        else:
            thrust = 0.0
        if landed:
            self.reset()
            return (thrust, 0.0, 0.0, 0.0)
        euler = frames.euler_from_quat(q_wxyz)
        rates = frames.euler_rates_from_body_rates(euler, omega_frd_rad_s)
        u_roll = self.roll.update(_clamp(cmd.roll_ref_rad, g.tilt_max_rad), euler[0], dt, rates[0])
        u_pitch = self.pitch.update(_clamp(cmd.pitch_ref_rad, g.tilt_max_rad), euler[1], dt, rates[1])
        u_yaw = self.yaw_rate.update(_clamp(cmd.yaw_rate_ref_rad_s, g.yaw_rate_max_rad_s), rates[2], dt)
        return (thrust, u_roll * p.ixx_kg_m2, u_pitch * p.iyy_kg_m2, u_yaw * p.izz_kg_m2)
