"""Scripted attitude doublets with plain pymavlink (SET_ATTITUDE_TARGET in GUIDED/OFFBOARD).

Takes off to --alt, then flies a doublet on each axis in turn: roll +A, -A, 0; pitch
+A, -A, 0; yaw rate +R, -R, 0 (each step --step seconds), re-centring over the start point
between axes, then lands. The responses are what an identification needs (thesis III:
phi_ref -> phi, theta_ref -> theta, psi_dot_ref -> psi_dot); record them with the
emulator's --log, `mavquad record`, or this script's --tlog.

    python -m sitl --speedup 5 &
    python tools/mission_doublet.py --connect udpout:127.0.0.1:14560 --tlog doublet.tlog

Uses tools/mission_box.py (keep both files together when copying).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mission_box import M, Vehicle  # noqa: E402

IGNORE_ROLL_PITCH_RATES = 0b011  # type_mask: use the quaternion for roll/pitch
IGNORE_ALL_RATES = 0b111


def euler_to_quat(roll: float, pitch: float, yaw: float) -> list[float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


class AttitudeFlight(Vehicle):
    """Vehicle + take off, hover thrust, attitude setpoints, re-centring, landing."""

    def take_off(self, alt_m: float) -> None:
        self.set_mode(4, 4, 3)  # GUIDED / AUTO.LOITER: modes both autopilots arm in
        if self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
            raise RuntimeError("arming refused")
        if self.px4:  # PX4 takes the takeoff altitude AMSL
            result = self.command(M.MAV_CMD_NAV_TAKEOFF, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan,
                                  self.home_amsl + alt_m)
        else:
            result = self.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt_m)
        if result != M.MAV_RESULT_ACCEPTED:
            raise RuntimeError(f"takeoff refused (MAV_RESULT {result})")
        self.wait("LOCAL_POSITION_NED", lambda m: abs(m.z + alt_m) < 0.2 and abs(m.vz) < 0.1, sim_s=30)
        self.alt_m = alt_m

    def hover_thrust(self) -> float:
        """The thrust the autopilot itself uses to hover (ATTITUDE_TARGET while holding)."""
        vals = [self.wait("ATTITUDE_TARGET").thrust for _ in range(10)]
        return sorted(vals)[len(vals) // 2]

    def attitude(self, roll: float, pitch: float, yaw_rate: float, thrust: float, yaw: float = 0.0) -> None:
        mask = IGNORE_ROLL_PITCH_RATES if yaw_rate != 0.0 else IGNORE_ALL_RATES
        self.m.mav.set_attitude_target_send(0, *self.target, mask, euler_to_quat(roll, pitch, yaw), 0, 0, yaw_rate,
                                            thrust)

    def hold_for(self, sim_s: float, roll: float, pitch: float, yaw_rate: float, thrust: float) -> None:
        start = self.sim_ms
        while self.sim_ms - start < sim_s * 1000:
            self.attitude(roll, pitch, yaw_rate, thrust, self.yaw)
            for _ in range(3):  # ~20 Hz of setpoints at 50 Hz telemetry
                m = self.recv()
                if m is not None and m.get_type() == "ATTITUDE":
                    self.yaw = m.yaw if yaw_rate == 0.0 else self.yaw

    def enter_attitude_mode(self) -> None:
        if self.px4:
            for _ in range(5):
                self.attitude(0, 0, 0, self.thrust_hover, self.yaw)
            self.set_mode(0, 6, 0)  # OFFBOARD
        # ArduPilot GUIDED takes attitude targets as they come

    def recentre(self, sim_s: float = 6.0) -> None:
        """Fly back over the start point (position setpoints), then stream attitude again."""
        if self.px4:
            self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3)  # HOLD...
            lat, lon = self.home_latlon
            self.m.mav.command_int_send(*self.target, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION,
                                        0, 0, -1, 0, 0, math.nan, lat, lon, self.alt_m)
            self.wait_any(("COMMAND_ACK",))
        start = self.sim_ms
        while self.sim_ms - start < sim_s * 1000:
            if not self.px4:
                self.m.mav.set_position_target_local_ned_send(0, *self.target, M.MAV_FRAME_LOCAL_NED, 0b100111111000,
                                                              0, 0, -self.alt_m, 0, 0, 0, 0, 0, 0, self.yaw, 0)
            for _ in range(5):
                self.recv()
        self.enter_attitude_mode()

    def land(self) -> None:
        self.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, 0, 0, 0)
        self.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED,
                  sim_s=60)


def connect(url: str, tlog: str | None, alt_m: float) -> AttitudeFlight:
    v = AttitudeFlight(url)
    if tlog:
        v.log_to(tlog)
    home = v.home()
    v.home_amsl, v.home_latlon = home.altitude / 1000, (home.latitude, home.longitude)
    if not v.px4:  # ArduPilot: make SET_ATTITUDE_TARGET thrust a thrust, not a climb rate (GUID_OPTIONS bit 3)
        v.m.mav.param_set_send(*v.target, b"GUID_OPTIONS", 8, M.MAV_PARAM_TYPE_INT32)
        v.wait("PARAM_VALUE", lambda m: m.param_id == "GUID_OPTIONS", sim_s=5)
    v.take_off(alt_m)
    v.yaw = v.wait("ATTITUDE").yaw
    v.thrust_hover = v.hover_thrust()
    v.enter_attitude_mode()
    return v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", default="udpout:127.0.0.1:14560")
    ap.add_argument("--alt", type=float, default=5.0, help="altitude above home [m]")
    ap.add_argument("--angle", type=float, default=10.0, help="roll/pitch doublet amplitude [deg]")
    ap.add_argument("--rate", type=float, default=45.0, help="yaw-rate doublet amplitude [deg/s]")
    ap.add_argument("--step", type=float, default=1.0, help="duration of each half of a doublet [s]")
    ap.add_argument("--tlog", help="also write what this script receives to a .tlog")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    v = connect(a.connect, a.tlog, a.alt)
    th, A, R = v.thrust_hover, math.radians(a.angle), math.radians(a.rate)
    peaks = {}
    for axis, (pos, neg) in (("roll", ((A, 0, 0), (-A, 0, 0))), ("pitch", ((0, A, 0), (0, -A, 0))),
                             ("yaw_rate", ((0, 0, R), (0, 0, -R)))):
        v.hold_for(1.0, 0, 0, 0, th)
        v.hold_for(a.step, *pos, th)
        peaks[axis] = getattr(v.wait("ATTITUDE"), {"roll": "roll", "pitch": "pitch", "yaw_rate": "yawspeed"}[axis])
        v.hold_for(a.step, *neg, th)
        v.hold_for(a.step, 0, 0, 0, th)
        v.recentre()
    v.land()
    v.close()
    r = {"hover_thrust": th, "response_at_end_of_first_step": peaks, "disarmed": not v.armed}
    print(json.dumps(r) if a.json else f"doublets flown; hover thrust {th:.3f}; landed and disarmed: {r['disarmed']}")
    return 0 if r["disarmed"] else 1


if __name__ == "__main__":
    sys.exit(main())
