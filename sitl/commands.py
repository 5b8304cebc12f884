"""COMMAND_LONG / COMMAND_INT: each command's checks and effect, answered with COMMAND_ACK.

A handler returns the MAV_RESULT; raising codec.Reject (a used parameter is NaN, out of
range...) answers DENIED. Unknown commands are UNSUPPORTED. NaN in a parameter a command
does not use is "unset", never an error. A mixin of sitl.vehicle.Vehicle.
"""

from __future__ import annotations

import math
from typing import Callable

from models import frames
from models.position import PositionTarget
from sitl import codec
from sitl.codec import Command, Reject
from sitl.flight import Setpoint, _AutoState
from sitl.personality import Mode

NAN = float("nan")
FORCE_MAGIC = 21196

MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_REPOSITION = 192
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAV_CMD_PREFLIGHT_STORAGE = 245
MAV_CMD_MISSION_START = 300
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_GET_HOME_POSITION = 410
MAV_CMD_GET_MESSAGE_INTERVAL = 510
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520


class Commands:
    def _on_command_long(self, f, s, c, peer) -> None:
        self._command(codec.decode_command_long(f), s, c, peer)

    def _on_command_int(self, f, s, c, peer) -> None:
        self._command(codec.decode_command_int(f), s, c, peer)

    def _command(self, cmd: Command, s: int, c: int, peer) -> None:
        if not self._for_us(cmd.target_system, cmd.target_component):
            return
        handler = _COMMANDS.get(cmd.command)
        if handler is None:
            result = codec.MAV_RESULT_UNSUPPORTED
        else:
            try:
                result = handler(self, cmd, s, c, peer)
            except Reject as e:
                self.counters.invalid += 1
                self.status(codec.MAV_SEVERITY_WARNING, str(e))
                result = codec.MAV_RESULT_DENIED
        self.send(codec.command_ack(cmd.command, result, s, c), peer)

    # -- commands (return MAV_RESULT) ------------------------------------------

    def _cmd_arm(self, cmd: Command, s, c, peer) -> int:
        p1, p2 = cmd.params[0], cmd.param(2, 0.0)
        if p1 not in (0.0, 1.0):
            raise Reject(f"ARM_DISARM: param1 must be 0 or 1, got {p1}")
        force = p2 == FORCE_MAGIC
        why = self.arm(force) if p1 == 1.0 else self.disarm(force)
        if why:
            self.status(codec.MAV_SEVERITY_CRITICAL, ("PreArm: " if p1 == 1.0 else "Disarm: ") + why)
            return self.pers.arm_refused_result
        return codec.MAV_RESULT_ACCEPTED

    def _cmd_takeoff(self, cmd: Command, s, c, peer) -> int:
        z = cmd.param(7)
        if z != z:
            alt = self.takeoff_alt_m()
        elif self.pers.name == "px4" or (cmd.is_int and cmd.frame in (codec.MAV_FRAME_GLOBAL, codec.MAV_FRAME_GLOBAL_INT)):
            alt = z - self.home[2]  # PX4 takes AMSL
        else:
            alt = z
        if not math.isfinite(alt) or not 0.2 <= alt <= 1000.0:
            raise Reject(f"NAV_TAKEOFF: altitude {alt:g} m out of range")
        if not self.armed:
            self.status(codec.MAV_SEVERITY_WARNING, "Takeoff: not armed")
            return codec.MAV_RESULT_FAILED
        if self.pers.name == "px4":
            self.p.values["MIS_TAKEOFF_ALT"] = alt
            why = self.set_mode(Mode.TAKEOFF)
            return codec.MAV_RESULT_FAILED if why else codec.MAV_RESULT_ACCEPTED
        if self.mode != Mode.GUIDED or not self.landed:
            self.status(codec.MAV_SEVERITY_WARNING, "Takeoff: needs GUIDED and landed")
            return codec.MAV_RESULT_FAILED
        n, e, _ = self.state.pos_ned_m
        self.setpoint = Setpoint("position", self.t, PositionTarget((n, e, -alt), (0.0, 0.0, 0.0), self.state.euler_rad[2]))
        self.flying_intent = True
        return codec.MAV_RESULT_ACCEPTED

    def _cmd_land(self, cmd: Command, s, c, peer) -> int:
        if not self.armed:
            return codec.MAV_RESULT_FAILED
        self.set_mode(Mode.LAND)
        return codec.MAV_RESULT_ACCEPTED

    def _cmd_rtl(self, cmd: Command, s, c, peer) -> int:
        if not self.armed:
            return codec.MAV_RESULT_FAILED
        self.set_mode(Mode.RTL)
        return codec.MAV_RESULT_ACCEPTED

    def _cmd_set_mode(self, cmd: Command, s, c, peer) -> int:
        base, custom = cmd.params[0], cmd.params[1]
        if not (math.isfinite(base) and math.isfinite(custom)) or not int(base) & codec.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            raise Reject("DO_SET_MODE: needs base_mode with CUSTOM_MODE_ENABLED and a custom mode")
        sub = cmd.param(3)
        if self.pers.name == "px4" and int(custom) < 256:
            mode = self.pers.decode_mode(int(custom), int(sub) if sub == sub else 0)
        else:
            mode = self.pers.decode_mode(int(custom))
        if mode is None:
            self.status(codec.MAV_SEVERITY_WARNING, f"Unknown mode {custom:g}")
            return codec.MAV_RESULT_FAILED
        why = self.set_mode(mode)
        if why:
            self.status(codec.MAV_SEVERITY_WARNING, why)
            return codec.MAV_RESULT_FAILED if self.pers.name == "ardupilot" else codec.MAV_RESULT_TEMPORARILY_REJECTED
        return codec.MAV_RESULT_ACCEPTED

    def _cmd_reposition(self, cmd: Command, s, c, peer) -> int:
        if not self.armed or self.landed:
            self.status(codec.MAV_SEVERITY_WARNING, "Reposition: not flying")
            return codec.MAV_RESULT_FAILED
        here = self.state.pos_ned_m
        lat, lon = cmd.params[4], cmd.params[5]
        if cmd.is_int:
            lat, lon = lat / 1e7, lon / 1e7
            relative = cmd.frame in (codec.MAV_FRAME_GLOBAL_RELATIVE_ALT, codec.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
            if cmd.frame not in codec.GLOBAL_FRAMES:
                raise Reject(f"DO_REPOSITION: unsupported frame {cmd.frame}")
            if cmd.params[4] == 0 and cmd.params[5] == 0:
                lat = lon = NAN
        else:
            relative = self.pers.name == "ardupilot"
        alt = cmd.param(7)
        n, e, d = here
        if math.isfinite(lat) and math.isfinite(lon):
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                raise Reject("DO_REPOSITION: latitude/longitude out of range")
            n, e, _ = frames.geodetic_to_ned(lat, lon, self.home[2], self.home)
            if math.hypot(n - here[0], e - here[1]) > 50_000.0:
                raise Reject("DO_REPOSITION: target further than 50 km")
        if math.isfinite(alt):
            d = -alt if relative else -(alt - self.home[2])
        yaw_deg = cmd.param(4)
        yaw = math.radians(yaw_deg) if math.isfinite(yaw_deg) else self.state.euler_rad[2]
        target = PositionTarget((n, e, min(d, -0.5)), (0.0, 0.0, 0.0), yaw)
        if self.pers.name == "px4":
            self.set_mode(Mode.HOLD)
            self.hold = target
            return codec.MAV_RESULT_ACCEPTED
        if self.mode != Mode.GUIDED:
            if int(cmd.param(2, 0.0)) & 1:  # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
                self.set_mode(Mode.GUIDED)
            else:
                self.status(codec.MAV_SEVERITY_WARNING, "Reposition: needs GUIDED")
                return codec.MAV_RESULT_FAILED
        self.setpoint = Setpoint("position", self.t, target)
        return codec.MAV_RESULT_ACCEPTED

    def _cmd_set_interval(self, cmd: Command, s, c, peer) -> int:
        mid, us = cmd.params[0], cmd.params[1]
        if not (math.isfinite(mid) and math.isfinite(us)):
            raise Reject("SET_MESSAGE_INTERVAL: message id and interval must be numbers")
        return self._set_interval(int(mid), int(us), peer)

    def _cmd_get_interval(self, cmd: Command, s, c, peer) -> int:
        mid = cmd.params[0]
        if not math.isfinite(mid):
            raise Reject("GET_MESSAGE_INTERVAL: message id must be a number")
        return self._set_interval(int(mid), None, peer)

    def _cmd_request_message(self, cmd: Command, s, c, peer) -> int:
        mid = cmd.params[0]
        if not math.isfinite(mid):
            raise Reject("REQUEST_MESSAGE: message id must be a number")
        return codec.MAV_RESULT_ACCEPTED if self._request_message(int(mid), peer) else codec.MAV_RESULT_DENIED

    def _cmd_capabilities(self, cmd: Command, s, c, peer) -> int:
        self._request_message(148, peer)
        return codec.MAV_RESULT_ACCEPTED

    def _cmd_home(self, cmd: Command, s, c, peer) -> int:
        self._request_message(242, peer)
        return codec.MAV_RESULT_ACCEPTED

    def _cmd_mission_start(self, cmd: Command, s, c, peer) -> int:
        first = cmd.param(1)
        if math.isfinite(first) and 0 <= first < len(self.mission.items):
            self.mission.current = int(first)
        why = self.set_mode(Mode.AUTO)
        if why:
            self.status(codec.MAV_SEVERITY_WARNING, why)
            return codec.MAV_RESULT_FAILED
        return codec.MAV_RESULT_ACCEPTED

    def _cmd_set_current(self, cmd: Command, s, c, peer) -> int:
        seq = cmd.params[0]
        if not math.isfinite(seq) or not self.mission.set_current(int(seq)):
            raise Reject("DO_SET_MISSION_CURRENT: no such item")
        self._auto = _AutoState()
        self.send(codec.mission_current(self.mission.current, len(self.mission.items)), None)
        return codec.MAV_RESULT_ACCEPTED

    def _cmd_storage(self, cmd: Command, s, c, peer) -> int:
        op = cmd.params[0]
        if op not in (0.0, 1.0):
            return codec.MAV_RESULT_ACCEPTED  # other storage ops: nothing to do here
        if not self.params_file:
            self.status(codec.MAV_SEVERITY_WARNING, "Params: no params_file configured")
            return codec.MAV_RESULT_FAILED
        try:
            if op == 1.0:
                self.p.save(self.params_file)
                self.status(codec.MAV_SEVERITY_INFO, "Params saved")
            else:
                for problem in self.p.load(self.params_file):
                    self.status(codec.MAV_SEVERITY_WARNING, problem)
        except (OSError, ValueError) as e:
            self.status(codec.MAV_SEVERITY_WARNING, f"Params: {e}")
            return codec.MAV_RESULT_FAILED
        return codec.MAV_RESULT_ACCEPTED

    # -- parameters ---------------------------------------------------------------


_COMMANDS: dict[int, Callable[..., int]] = {
    MAV_CMD_COMPONENT_ARM_DISARM: Commands._cmd_arm,
    MAV_CMD_NAV_TAKEOFF: Commands._cmd_takeoff,
    MAV_CMD_NAV_LAND: Commands._cmd_land,
    MAV_CMD_NAV_RETURN_TO_LAUNCH: Commands._cmd_rtl,
    MAV_CMD_DO_SET_MODE: Commands._cmd_set_mode,
    MAV_CMD_DO_REPOSITION: Commands._cmd_reposition,
    MAV_CMD_SET_MESSAGE_INTERVAL: Commands._cmd_set_interval,
    MAV_CMD_GET_MESSAGE_INTERVAL: Commands._cmd_get_interval,
    MAV_CMD_REQUEST_MESSAGE: Commands._cmd_request_message,
    MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: Commands._cmd_capabilities,
    MAV_CMD_GET_HOME_POSITION: Commands._cmd_home,
    MAV_CMD_MISSION_START: Commands._cmd_mission_start,
    MAV_CMD_DO_SET_MISSION_CURRENT: Commands._cmd_set_current,
    MAV_CMD_PREFLIGHT_STORAGE: Commands._cmd_storage,
}
