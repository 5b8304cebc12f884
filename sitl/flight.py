"""Flight modes: what each mode makes of the vehicle state, as a pilot command.

STABILIZE flies the sticks directly (mid throttle = hover); ALT_HOLD and LOITER turn the
throttle into a climb rate and LOITER the sticks into a velocity; GUIDED flies the latest
setpoint; LAND, RTL, TAKEOFF, HOLD and AUTO are the autopilot's own. Everything that needs a
position loop goes through models.position.PositionController (thesis eq. 14-16), which flies
any VehicleModel through its hover_thrust_norm. A mixin of sitl.vehicle.Vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from models import frames
from models.position import PositionTarget
from models.vehicle import PilotCommand
from sitl import codec, mission
from sitl.personality import Mode
from sitl.sticks import StickInput

NAN = float("nan")
LANDED_SETTLE_S = 0.3
TAKEOFF_DONE_M = 0.3  # within this of the takeoff altitude counts as reached


@dataclass
class Setpoint:
    kind: str  # "position" | "velocity" | "attitude" | "level" (attitude-target loss: level, hold height)
    t: float
    target: PositionTarget | None = None
    att: codec.AttitudeTarget | None = None


@dataclass
class _AutoState:
    version: int = -1
    seq: int = -1
    target: PositionTarget | None = None
    arrived_t: float | None = None
    phase_land: bool = False
    landing: bool = False
    last: PositionTarget | None = None


class FlightModes:
    def _fly(self, target: PositionTarget, dt: float) -> PilotCommand:
        return self.pc.update(self.state, target, self.model.hover_thrust_norm, dt)

    def _ground_idle(self, target_d: float) -> bool:
        """On the ground with nothing asking to climb: keep the motors at idle."""
        if self.landed and not self.flying_intent and target_d >= self.state.pos_ned_m[2] - 0.2:
            self.pc.reset()
            return True
        if self.landed and target_d >= self.state.pos_ned_m[2] - 0.05:
            self.flying_intent = False
            self.pc.reset()
            return True
        return False

    def _command_for_mode(self, dt: float) -> PilotCommand:
        m = self.mode
        if m == Mode.STABILIZE:
            return self._stabilize()
        if m in (Mode.ALT_HOLD, Mode.LOITER):
            return self._stick_hold(dt, position=(m == Mode.LOITER))
        if m in (Mode.GUIDED, Mode.GUIDED_NOGPS):
            return self._guided(dt)
        if m in (Mode.HOLD, Mode.TAKEOFF):
            if m == Mode.TAKEOFF and self.hold and abs(self.state.pos_ned_m[2] - self.hold.pos_ned_m[2]) < TAKEOFF_DONE_M:
                target = self.hold
                self.set_mode(Mode.HOLD)
                self.hold = target  # hold the takeoff altitude, not where the switch happened
            tgt = self.hold or self._here_target()
            if self._ground_idle(tgt.pos_ned_m[2]):
                return PilotCommand()
            return self._fly(tgt, dt)
        if m == Mode.LAND:
            return self._land(dt)
        if m == Mode.RTL:
            return self._rtl(dt)
        if m == Mode.AUTO:
            return self._auto_step(dt)
        return PilotCommand()

    def _stabilize(self) -> PilotCommand:
        st = self.stick_input()
        if st is None:
            return PilotCommand()
        ang = math.radians(self.p["ANGLE_MAX_DEG"])
        hover = self.model.hover_thrust_norm
        # mid stick = hover (ArduPilot MOT_THST_HOVER), linear on both halves
        thr = st.throttle
        thrust = thr / 0.5 * hover if thr < 0.5 else hover + (thr - 0.5) / 0.5 * (1.0 - hover)
        if thr < 0.05 and self.landed:
            thrust = 0.0
        return PilotCommand(st.roll * ang, st.pitch * ang, st.yaw * math.radians(self.p["PILOT_Y_RATE"]), thrust)

    def _climb_rate(self, thr: float) -> float:
        """Throttle stick 0..1 -> climb rate up [m/s], dead zone around mid stick."""
        dz = 0.1
        if thr > 0.5 + dz:
            return (thr - 0.5 - dz) / (0.5 - dz) * self.p["PILOT_SPEED_UP"]
        if thr < 0.5 - dz:
            return -(0.5 - dz - thr) / (0.5 - dz) * self.p["PILOT_SPEED_DN"]
        return 0.0

    def _stick_hold(self, dt: float, position: bool) -> PilotCommand:
        st = self.stick_input()
        if st is None:  # failsafe hold (ArduPilot LOITER without a pilot): centred sticks
            st = StickInput(0.0, 0.0, 0.0, 0.5)
        s = self.state
        n, e, d = s.pos_ned_m
        hold = self.hold or self._here_target()
        climb = self._climb_rate(st.throttle)
        if self.landed and climb <= 0.0:
            self.hold = hold._replace(pos_ned_m=(n, e, d))
            self.pc.reset()
            return PilotCommand()
        yaw_rate = st.yaw * math.radians(self.p["PILOT_Y_RATE"])
        pd = d if climb != 0.0 else hold.pos_ned_m[2]
        if position:
            yaw = s.euler_rad[2]
            fwd, right = -st.pitch * self.p["LOIT_SPEED_M_S"], st.roll * self.p["LOIT_SPEED_M_S"]
            vn, ve = fwd * math.cos(yaw) - right * math.sin(yaw), fwd * math.sin(yaw) + right * math.cos(yaw)
            # sticks out: fly the stick velocity; centred: brake to a stop, then hold where it stopped
            moving = st.roll != 0.0 or st.pitch != 0.0 or math.hypot(*s.vel_ned_m_s[:2]) > 0.3
            pn, pe = (NAN, NAN) if moving else hold.pos_ned_m[:2]
            self.hold = PositionTarget(((n, e) if moving else (pn, pe)) + (pd,), (0.0, 0.0, 0.0), NAN)
            tgt = PositionTarget((pn, pe, NAN if climb else pd), (vn, ve, -climb), NAN, yaw_rate)
            return self._fly(tgt, dt)
        self.hold = PositionTarget((n, e, pd), (0.0, 0.0, 0.0), NAN)
        tgt = PositionTarget((NAN, NAN, NAN if climb else pd), (0.0, 0.0, -climb), NAN, yaw_rate)
        cmd = self._fly(tgt, dt)
        ang = math.radians(self.p["ANGLE_MAX_DEG"])
        return PilotCommand(st.roll * ang, st.pitch * ang, yaw_rate, cmd.thrust_norm)

    def _guided(self, dt: float) -> PilotCommand:
        sp = self.setpoint
        if sp is None:
            if self.landed:
                return PilotCommand()
            self.setpoint = sp = Setpoint("position", self.t, self._here_target())
        if sp.kind == "attitude" and sp.att is not None:
            return self._attitude(sp.att, dt)
        if sp.kind == "level" and sp.target is not None:
            cmd = self._fly(sp.target, dt)
            return PilotCommand(0.0, 0.0, 0.0, cmd.thrust_norm)
        if self.mode == Mode.GUIDED_NOGPS:  # no position control without GPS: level, hold climb 0
            return self._level_hold(dt)
        tgt = sp.target
        assert tgt is not None
        td = tgt.pos_ned_m[2] if tgt.pos_ned_m[2] == tgt.pos_ned_m[2] else self.state.pos_ned_m[2] + tgt.vel_ned_m_s[2]
        if self._ground_idle(td):
            return PilotCommand()
        return self._fly(tgt, dt)

    def _level_hold(self, dt: float) -> PilotCommand:
        cmd = self._fly(PositionTarget((NAN, NAN, NAN), (0.0, 0.0, 0.0), NAN), dt)
        return PilotCommand(0.0, 0.0, 0.0, cmd.thrust_norm)

    def _attitude(self, a: codec.AttitudeTarget, dt: float) -> PilotCommand:
        m = a.type_mask
        s = self.state
        roll, pitch, yaw = s.euler_rad
        tilt = math.radians(self.p["ANGLE_MAX_DEG"]) * 1.5
        if not m & codec.ATT_IGNORE_ATTITUDE:
            r_ref, p_ref, y_ref = frames.euler_from_quat(frames.quat_normalize(a.q_wxyz))
        else:
            r0, p0 = self._rates_ref
            pr = 0.0 if m & codec.ATT_IGNORE_ROLL_RATE else a.body_rates_frd_rad_s[0]
            qr = 0.0 if m & codec.ATT_IGNORE_PITCH_RATE else a.body_rates_frd_rad_s[1]
            r_ref, p_ref, y_ref = r0 + pr * dt, p0 + qr * dt, NAN
        r_ref = max(-tilt, min(tilt, r_ref))
        p_ref = max(-tilt, min(tilt, p_ref))
        self._rates_ref = (r_ref, p_ref)
        ymax = math.radians(self.p["PILOT_Y_RATE"]) * 2.0
        if not m & codec.ATT_IGNORE_YAW_RATE:
            yaw_rate = a.body_rates_frd_rad_s[2]
        elif y_ref == y_ref:
            yaw_rate = 2.0 * frames.wrap_pi(y_ref - yaw)
        else:
            yaw_rate = 0.0
        yaw_rate = max(-ymax, min(ymax, yaw_rate))
        hover = self.model.hover_thrust_norm
        if m & codec.ATT_IGNORE_THROTTLE:
            climb = 0.0
            thrust = None
        elif self._thrust_is_climb_rate():
            th = a.thrust
            climb = (th - 0.5) * 2.0 * (self.p["PILOT_SPEED_UP"] if th > 0.5 else self.p["PILOT_SPEED_DN"])
            thrust = None
        else:
            th = a.thrust
            if m & codec.ATT_THRUST_BODY_SET and a.thrust_body is not None:
                th = -a.thrust_body[2]  # body FRD: thrust points up = negative z
            thrust = max(0.0, min(1.0, th))
            climb = 0.0
        if thrust is None:
            if self.landed and climb <= 0.0 and not self.flying_intent:
                return PilotCommand()
            cmd = self._fly(PositionTarget((NAN, NAN, NAN), (0.0, 0.0, -climb), NAN), dt)
            thrust = cmd.thrust_norm
        elif self.landed and thrust <= hover:
            return PilotCommand(0.0, 0.0, 0.0, thrust)
        return PilotCommand(r_ref, p_ref, yaw_rate, thrust)

    def _descent_speed(self) -> float:
        alt = -self.state.pos_ned_m[2]
        return self.p["LAND_SPEED_M_S"] if alt < 5.0 else max(self.p["LAND_SPEED_M_S"], self.p["PILOT_SPEED_DN"])

    def _land(self, dt: float) -> PilotCommand:
        if self.landed and self.t - self._landed_since >= LANDED_SETTLE_S:
            return PilotCommand()
        hold = self.hold or self._here_target()
        n, e, _ = hold.pos_ned_m
        return self._fly(PositionTarget((n, e, NAN), (0.0, 0.0, self._descent_speed()), hold.yaw_rad), dt)

    def _rtl(self, dt: float) -> PilotCommand:
        s = self.state
        rtl_d = -max(self.p["RTL_ALT_M"], -s.pos_ned_m[2])
        if self._rtl_phase == 0:  # climb
            self.hold = PositionTarget((s.pos_ned_m[0], s.pos_ned_m[1], rtl_d), (0.0, 0.0, 0.0), s.euler_rad[2])
            self._rtl_phase = 1
        if self.landed and self._rtl_phase < 3 and self.t - self._landed_since >= LANDED_SETTLE_S:
            self._rtl_phase = 3
        h = self.hold
        assert h is not None
        if self._rtl_phase == 1:
            if abs(s.pos_ned_m[2] - h.pos_ned_m[2]) < 0.5:
                self.hold = PositionTarget((0.0, 0.0, h.pos_ned_m[2]), (0.0, 0.0, 0.0), h.yaw_rad)
                self._rtl_phase = 2
            return self._fly(h, dt)
        if self._rtl_phase == 2:
            if math.hypot(s.pos_ned_m[0], s.pos_ned_m[1]) < self.p["WP_RADIUS_M"] * 2 and math.hypot(*s.vel_ned_m_s[:2]) < 0.3:
                self.hold = PositionTarget((0.0, 0.0, NAN), (0.0, 0.0, 0.0), h.yaw_rad)
                self._rtl_phase = 3
            return self._fly(h, dt)
        if self.landed:
            return PilotCommand()
        return self._fly(PositionTarget((0.0, 0.0, NAN), (0.0, 0.0, self._descent_speed()), h.yaw_rad), dt)

    # -- AUTO -----------------------------------------------------------------------

    def _auto_step(self, dt: float) -> PilotCommand:
        a = self._auto
        items = self.mission.items
        if a.version != self.mission.version:
            self._auto = a = _AutoState(version=self.mission.version)
        s = self.state
        while True:
            seq = self.mission.current
            if seq >= len(items):
                tgt = a.last or self._here_target()
                if self._ground_idle(tgt.pos_ned_m[2]):
                    return PilotCommand()
                return self._fly(tgt, dt)
            item = items[seq]
            if item.command not in mission.NAV_COMMANDS or (self.pers.mission_home_item and seq == 0):
                self.mission.current += 1
                continue
            break
        if a.seq != seq:
            a.seq, a.arrived_t, a.landing = seq, None, False
            here = s.pos_ned_m
            if item.command == mission.MAV_CMD_NAV_TAKEOFF:
                _, _, d = mission.item_target_ned(item, self.home, here)
                a.target = PositionTarget((here[0], here[1], min(d, -0.5)), (0.0, 0.0, 0.0), s.euler_rad[2])
                self.flying_intent = True
            elif item.command == mission.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                a.target = PositionTarget((0.0, 0.0, min(here[2], -self.p["RTL_ALT_M"])), (0.0, 0.0, 0.0), s.euler_rad[2])
            elif item.command == mission.MAV_CMD_NAV_LAND:
                n, e, _ = mission.item_target_ned(item, self.home, here)
                a.target = PositionTarget((n, e, here[2]), (0.0, 0.0, 0.0), s.euler_rad[2])
            else:
                n, e, d = mission.item_target_ned(item, self.home, here)
                yaw = math.radians(item.params[3]) if math.isfinite(item.params[3]) and item.params[3] != 0 else s.euler_rad[2]
                a.target = PositionTarget((n, e, d), (0.0, 0.0, 0.0), yaw)
        tgt = a.target
        assert tgt is not None
        lands = item.command in (mission.MAV_CMD_NAV_LAND, mission.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        if lands and a.phase_land:
            a.landing = True
            if self.landed:
                return PilotCommand()
            return self._fly(PositionTarget((tgt.pos_ned_m[0], tgt.pos_ned_m[1], NAN), (0.0, 0.0, self._descent_speed()),
                                            tgt.yaw_rad), dt)
        if self._ground_idle(tgt.pos_ned_m[2]) and item.command != mission.MAV_CMD_NAV_TAKEOFF:
            return PilotCommand()
        err = math.dist(s.pos_ned_m, tgt.pos_ned_m)
        radius = item.params[1] if math.isfinite(item.params[1]) and item.params[1] > 0 else self.p["WP_RADIUS_M"]
        if item.command == mission.MAV_CMD_NAV_TAKEOFF:
            reached = abs(s.pos_ned_m[2] - tgt.pos_ned_m[2]) < max(radius, TAKEOFF_DONE_M)
        else:
            reached = err < radius
        if reached and a.arrived_t is None:
            a.arrived_t = self.t
            if not lands:
                self.send(codec.mission_item_reached(seq), None)
        if lands:  # over the land point (RTL: over home at the return altitude): descend
            if reached or math.hypot(s.pos_ned_m[0] - tgt.pos_ned_m[0], s.pos_ned_m[1] - tgt.pos_ned_m[1]) < radius:
                a.phase_land = True
            return self._fly(tgt, dt)
        hold_s = item.params[0] if item.command in (mission.MAV_CMD_NAV_WAYPOINT, mission.MAV_CMD_NAV_LOITER_TIME) \
            and math.isfinite(item.params[0]) else 0.0
        if a.arrived_t is not None and self.t - a.arrived_t >= hold_s:
            a.last = tgt
            self.mission.current = seq + 1
            if self.mission.current < len(items):
                self.send(codec.mission_current(self.mission.current, len(items)), None)
        return self._fly(tgt, dt)
