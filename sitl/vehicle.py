"""The autopilot: arming, modes, failsafes, input arbitration, parameters, mission I/O.

Commands live in sitl/commands.py and the flight modes in sitl/flight.py (mixins).

It talks to the outside through `send(msg, peer)` (peer None = every peer) and decoded
messages; it never sees sockets or pymavlink. Each tick the emulator calls
`handle(inbound)` for what arrived, then `update(t, dt)` for the pilot command the model
flies, then `after_step(state)`.

Which input wins (by mode):
- STABILIZE / ALT_HOLD / LOITER (PX4 MANUAL, ALTCTL, POSCTL): the sticks, i.e. the latest
  RC_CHANNELS_OVERRIDE or MANUAL_CONTROL per channel. Setpoints are ignored.
- GUIDED (PX4 OFFBOARD): the most recent setpoint, attitude (SET_ATTITUDE_TARGET) or
  position/velocity (SET_POSITION_TARGET_LOCAL_NED, NAV_TAKEOFF, DO_REPOSITION); sticks
  are ignored. GUIDED_NOGPS: attitude setpoints only.
- AUTO / RTL / LAND / HOLD / TAKEOFF: the autopilot itself; sticks and setpoints ignored.
Failsafes (actions are parameters): RC loss in a stick mode (FS_RC_ACT), setpoint loss in
GUIDED/OFFBOARD (GUID_TIMEOUT / COM_OF_LOSS_T, FS_TGT_ACT), GCS heartbeat loss
(FS_GCS_TIMEOUT, FS_GCS_ACT; only once a GCS heartbeat has been seen).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from models import frames
from models.pid import PidGains
from models.position import PositionController, PositionGains, PositionTarget
from models.vehicle import PilotCommand, VehicleModel, VehicleState
from sitl import codec, mission, params as P
from sitl.codec import Msg, Reject
from sitl.commands import Commands
from sitl.flight import LANDED_SETTLE_S, FlightModes, Setpoint, _AutoState
from sitl.personality import STICK_MODES, Mode, Personality
from sitl.sticks import Sticks

NAN = float("nan")


@dataclass
class Counters:
    wrong_target: int = 0
    invalid: int = 0  # decodable but unusable values (NaN, bad quaternion, range)
    ignored: int = 0  # valid but not accepted in the current mode
    unsupported: int = 0  # messages we do not handle



class Vehicle(FlightModes, Commands):
    def __init__(self, personality: Personality, model: VehicleModel, params: P.ParamStore,
                 model_params: dict[str, tuple[str, ...]], home: frames.Vec3, system_id: int,
                 send: Callable[[Msg, Any], None], on_message_interval: Callable[..., int],
                 on_request_message: Callable[[int, Any], bool], on_data_stream: Callable[..., None],
                 params_file: str = ""):
        self.pers = personality
        self.model = model
        self.p = params
        self.model_params = model_params
        self.home = home
        self.sysid = system_id
        self.send = send
        self._set_interval = on_message_interval
        self._request_message = on_request_message
        self._data_stream = on_data_stream
        self.params_file = params_file
        self.counters = Counters()
        self.sticks = Sticks()
        self.mission = mission.MissionStore(send)
        self.pc = PositionController(self._position_gains())
        self.armed = False
        self.mode = Mode.STABILIZE if personality.name == "ardupilot" else Mode.HOLD
        self.t = 0.0
        self.state: VehicleState = model.state
        self.cmd = PilotCommand()
        self.setpoint: Setpoint | None = None
        self.hold: PositionTarget | None = None  # HOLD/LOITER/LAND/TAKEOFF anchor
        self.landed = True
        self._landed_since = 0.0
        self._idle_since: float | None = None
        self.flying_intent = False  # a takeoff/climb was commanded since landing
        self.rc_failsafe = False
        self.model_fault_active = False
        self.batt_failsafe = False
        self.gcs_failsafe = False
        self.target_failsafe = False
        self.last_gcs_heartbeat: float | None = None
        self._rates_ref = (0.0, 0.0)  # roll/pitch refs when attitude targets give rates only
        self._auto = _AutoState()
        self._rtl_phase = 0
        self.mode_changed = False  # the emulator sends a HEARTBEAT at once when set
        self.param_queue: list[tuple[Any, list[str]]] = []  # PARAM_REQUEST_LIST replies, paced
        self._last_reject = ""
        params.observers.append(self._param_changed)

    def boot(self) -> None:
        """Enter the boot mode once the parameters are final (ArduPilot INITIAL_MODE)."""
        if "INITIAL_MODE" in self.p:
            mode = self.pers.decode_mode(int(self.p["INITIAL_MODE"]))
            if mode is not None and mode != Mode.AUTO:
                self.mode = mode

    # ------------------------------------------------------------------ helpers
    def _position_gains(self) -> PositionGains:
        d = PositionGains()
        p = self.p
        xy = PidGains(kp=p["PSC_XY_KP"], ki=p["PSC_XY_KI"], kd=p["PSC_XY_KD"], i_limit=d.xy.i_limit,
                      out_limit=d.xy.out_limit, i_zone=d.xy.i_zone)
        z = PidGains(kp=p["PSC_Z_KP"], ki=p["PSC_Z_KI"], kd=p["PSC_Z_KD"], i_limit=d.z.i_limit,
                     out_limit=d.z.out_limit, i_zone=d.z.i_zone)
        return PositionGains(xy=xy, z=z, yaw_kp=d.yaw_kp, yaw_rate_max_rad_s=d.yaw_rate_max_rad_s,
                             tilt_max_rad=math.radians(p["ANGLE_MAX_DEG"]), speed_max_m_s=p["WP_SPEED_M_S"])

    def _param_changed(self, name: str, value: float) -> None:
        if name.startswith("PSC_") or name in ("ANGLE_MAX_DEG", "WP_SPEED_M_S"):
            self.pc = PositionController(self._position_gains())
        elif name in self.model_params:
            self._rebuild_model(name, value)

    def _rebuild_model(self, name: str, value: float) -> None:
        to_dict = getattr(self.model, "to_dict", None)
        if to_dict is None:
            raise ValueError("this model cannot be changed at run time")
        doc = to_dict()
        path = self.model_params[name]
        old = P.get_path(doc, path)
        P.set_path(doc, path, int(value) if isinstance(old, int) and value == int(value) else value)
        new = type(self.model).from_dict(doc, f"parameter {name}")
        new.reset(self.model.state)
        self.model = new

    def status(self, sev: int, text: str) -> None:
        self.send(codec.statustext(sev, text), None)

    @property
    def rcmap(self) -> tuple[int, int, int, int]:
        p = self.p
        return (int(p["RCMAP_ROLL"]), int(p["RCMAP_PITCH"]), int(p["RCMAP_THROTTLE"]), int(p["RCMAP_YAW"]))

    def stick_input(self):
        return self.sticks.read(self.rcmap, self.t, self.p["RC_OVERRIDE_TIME"])

    def _here_target(self, yaw: float | None = None) -> PositionTarget:
        s = self.state
        return PositionTarget(pos_ned_m=s.pos_ned_m, vel_ned_m_s=(0.0, 0.0, 0.0),
                              yaw_rad=s.euler_rad[2] if yaw is None else yaw)

    def takeoff_alt_m(self) -> float:
        return self.p[P.takeoff_param(self.pers.name)]

    def target_timeout_s(self) -> float:
        return self.p[P.target_timeout_param(self.pers.name)]

    # ------------------------------------------------------------------ modes
    def set_mode(self, mode: Mode, reason: str = "") -> str | None:
        """Enter a mode; returns why not, or None."""
        if mode == Mode.AUTO and not any(i.command in mission.NAV_COMMANDS for i in self.mission.items):
            return "AUTO: mission has no navigation items"
        if self.pers.name == "px4" and mode == Mode.GUIDED and not self._setpoint_fresh():
            return "OFFBOARD: no recent setpoint"
        if mode == Mode.TAKEOFF and not self.armed:
            return "TAKEOFF: not armed"
        old = self.mode
        self.mode = mode
        self.hold = None
        self.target_failsafe = False
        self.pc.reset()
        if mode in (Mode.LOITER, Mode.HOLD, Mode.ALT_HOLD, Mode.LAND):
            self.hold = self._here_target()
        if mode == Mode.TAKEOFF:
            n, e, _ = self.state.pos_ned_m
            self.hold = PositionTarget(pos_ned_m=(n, e, -self.takeoff_alt_m()), yaw_rad=self.state.euler_rad[2])
            self.flying_intent = True
        if mode == Mode.AUTO:
            self._auto = _AutoState()
            start = 1 if self.pers.mission_home_item else 0
            self.mission.current = max(self.mission.current, min(start, len(self.mission.items) - 1))
        if mode == Mode.RTL:
            self._rtl_phase = 0
        if mode in (Mode.GUIDED, Mode.GUIDED_NOGPS) and old not in (Mode.GUIDED, Mode.GUIDED_NOGPS):
            if self.pers.name == "px4" and self._setpoint_fresh():
                pass  # fly the setpoint streamed before the switch (PX4 requires one)
            elif not self.landed:
                self.setpoint = Setpoint("position", self.t, self._here_target())
            else:
                self.setpoint = None
        if old != mode:
            self.mode_changed = True
            self.status(codec.MAV_SEVERITY_INFO, f"Mode {self.pers.report_mode(mode).value}{reason}")
        return None

    def _setpoint_fresh(self) -> bool:
        sp = self.setpoint
        return sp is not None and self.t - sp.t <= self.target_timeout_s()

    # ------------------------------------------------------------------ arming
    def prearm_problems(self) -> list[str]:
        out = []
        if self.mode in (Mode.RTL, Mode.LAND) or (self.mode == Mode.AUTO and self.pers.name == "ardupilot"):
            out.append(f"Mode {self.pers.report_mode(self.mode).value} not armable")
        if self.mode in STICK_MODES:
            sticks = self.stick_input()
            if sticks is None:
                out.append("no RC input (RC_CHANNELS_OVERRIDE / MANUAL_CONTROL)")
            elif sticks.throttle > 0.1:
                out.append("Throttle too high")
        roll, pitch, _ = self.state.euler_rad
        if math.hypot(roll, pitch) > math.radians(25.0):
            out.append("Leaning")
        return out

    def arm(self, force: bool) -> str | None:
        if self.armed:
            return None
        problems = [] if force or not self.p["ARMING_CHECK"] else self.prearm_problems()
        if problems:
            return problems[0]
        self.armed = True
        self._idle_since = self.t
        self.flying_intent = False
        self.pc.reset()
        self.mode_changed = True
        self.status(codec.MAV_SEVERITY_INFO, "Arming motors")
        return None

    def disarm(self, force: bool = False, reason: str = "") -> str | None:
        if not self.armed:
            return None
        if not force and not self.landed:
            return "vehicle is flying (force to disarm in the air)"
        self.armed = False
        self.setpoint = None
        self.flying_intent = False
        self.mode_changed = True
        self.status(codec.MAV_SEVERITY_INFO, f"Disarming motors{reason}")
        return None

    # ------------------------------------------------------------------ input
    def _for_us(self, ts: int, tc: int | None = None) -> bool:
        if ts not in (0, self.sysid) or (tc is not None and tc not in (0, 1)):
            self.counters.wrong_target += 1
            return False
        return True

    def handle(self, msg: Msg, src_sys: int, src_comp: int, peer) -> None:
        h = self._handlers.get(msg.name)
        if h is None:
            if msg.name not in _QUIET:
                self.counters.unsupported += 1
            return
        try:
            h(self, msg.fields, src_sys, src_comp, peer)
        except Reject as e:
            self.counters.invalid += 1
            self._last_reject = str(e)
        except (KeyError, TypeError, ValueError, OverflowError) as e:  # malformed fields
            self.counters.invalid += 1
            self._last_reject = f"{msg.name}: {e}"

    def _on_heartbeat(self, f, s, c, peer) -> None:
        # a ground station's heartbeat: type GCS, or from SYSID_MYGCS (as ArduPilot); another
        # vehicle or a companion computer on the link does not keep the GCS failsafe quiet
        if s != self.sysid and (int(f.get("type", -1)) == codec.MAV_TYPE_GCS or s == int(self.p["SYSID_MYGCS"])):
            self.last_gcs_heartbeat = self.t
            if self.gcs_failsafe:
                self.gcs_failsafe = False
                self.status(codec.MAV_SEVERITY_NOTICE, "GCS heartbeat regained")

    def _on_rc_override(self, f, s, c, peer) -> None:
        v = codec.decode_rc_override(f)
        if not self._for_us(v.target_system, v.target_component):
            return
        gcs = int(self.p["SYSID_MYGCS"])
        if gcs != 0 and s != gcs:
            self.counters.ignored += 1
            return
        before = self.sticks.rejected
        self.sticks.apply_override(v.channels, self.t)
        self.counters.invalid += self.sticks.rejected - before

    def _on_manual_control(self, f, s, c, peer) -> None:
        v = codec.decode_manual_control(f)
        if not self._for_us(v.target):
            return
        gcs = int(self.p["SYSID_MYGCS"])
        if gcs != 0 and s != gcs:
            self.counters.ignored += 1
            return
        before = self.sticks.rejected
        self.sticks.apply_manual_control(v, self.rcmap, self.t)
        self.counters.invalid += self.sticks.rejected - before

    def _on_attitude_target(self, f, s, c, peer) -> None:
        if not self._for_us(int(f["target_system"]), int(f["target_component"])):
            return
        v = codec.decode_attitude_target(f)
        if self.mode not in (Mode.GUIDED, Mode.GUIDED_NOGPS) and not (self.pers.name == "px4"):
            self.counters.ignored += 1
            return
        if self.pers.name == "px4" and self.mode != Mode.GUIDED:
            # PX4 wants setpoints streaming *before* OFFBOARD is entered: remember it
            self.setpoint = Setpoint("attitude", self.t, att=v)
            return
        if self.setpoint is None or self.setpoint.kind != "attitude":
            roll, pitch, _ = self.state.euler_rad
            self._rates_ref = (roll, pitch)
        self.setpoint = Setpoint("attitude", self.t, att=v)
        self.target_failsafe = False
        if not self.landed or self._attitude_wants_climb(v):
            self.flying_intent = True

    def _attitude_wants_climb(self, v: codec.AttitudeTarget) -> bool:
        if v.type_mask & codec.ATT_IGNORE_THROTTLE:
            return False
        if self._thrust_is_climb_rate():
            return v.thrust > 0.55
        return v.thrust > self.model.hover_thrust_norm

    def _thrust_is_climb_rate(self) -> bool:
        return self.pers.name == "ardupilot" and not (int(self.p["GUID_OPTIONS"]) & 8)

    def _on_position_target(self, f, s, c, peer) -> None:
        if not self._for_us(int(f["target_system"]), int(f["target_component"])):
            return
        v = codec.decode_position_target_local(f)
        target, kind = self._position_setpoint(v)
        if target is None:
            self.counters.ignored += 1
            return
        if self.pers.name == "px4":
            self.setpoint = Setpoint(kind, self.t, target)
            if self.mode != Mode.GUIDED:
                return
        elif self.mode != Mode.GUIDED:
            self.counters.ignored += 1
            return
        self.setpoint = Setpoint(kind, self.t, target)
        self.target_failsafe = False
        if not self.landed or target.pos_ned_m[2] < self.state.pos_ned_m[2] - 0.2 or target.vel_ned_m_s[2] < -0.1:
            self.flying_intent = True

    def _position_setpoint(self, v: codec.PositionTargetLocal) -> tuple[PositionTarget | None, str]:
        m = v.type_mask
        s = self.state
        yaw_now = s.euler_rad[2]
        pos = [NAN if m & b else x for b, x in zip((codec.POS_IGNORE_X, codec.POS_IGNORE_Y, codec.POS_IGNORE_Z), v.pos_m)]
        vel = [0.0 if m & b else x for b, x in zip((codec.POS_IGNORE_VX, codec.POS_IGNORE_VY, codec.POS_IGNORE_VZ), v.vel_m_s)]
        vel_given = [not (m & b) for b in (codec.POS_IGNORE_VX, codec.POS_IGNORE_VY, codec.POS_IGNORE_VZ)]
        if all(p != p for p in pos) and not any(vel_given):
            return None, ""  # acceleration-only setpoints are not supported
        if v.frame in (codec.MAV_FRAME_BODY_NED, codec.MAV_FRAME_BODY_OFFSET_NED, codec.MAV_FRAME_BODY_FRD):
            cy, sy = math.cos(yaw_now), math.sin(yaw_now)
            pos[0], pos[1] = cy * pos[0] - sy * pos[1], sy * pos[0] + cy * pos[1]
            vel[0], vel[1] = cy * vel[0] - sy * vel[1], sy * vel[0] + cy * vel[1]
        if v.frame != codec.MAV_FRAME_LOCAL_NED:  # offsets from where the vehicle is now
            pos = [p + h for p, h in zip(pos, s.pos_ned_m)]
        for i in range(3):  # neither position nor velocity on an axis: hold it where it is
            if pos[i] != pos[i] and not vel_given[i]:
                pos[i] = s.pos_ned_m[i]
        yaw = NAN if m & codec.POS_IGNORE_YAW else v.yaw_rad
        yaw_rate = 0.0 if m & codec.POS_IGNORE_YAW_RATE else v.yaw_rate_rad_s
        if yaw != yaw and m & codec.POS_IGNORE_YAW_RATE:
            yaw = self.setpoint.target.yaw_rad if self.setpoint and self.setpoint.target else yaw_now
        kind = "velocity" if any(p != p for p in pos) else "position"
        return PositionTarget(tuple(pos), tuple(vel), yaw, yaw_rate), kind  # type: ignore[arg-type]

    def _on_set_mode(self, f, s, c, peer) -> None:
        if not self._for_us(int(f["target_system"])):
            return
        mode = self.pers.decode_mode(int(f["custom_mode"]))
        if mode is None:
            self.status(codec.MAV_SEVERITY_WARNING, f"Unknown mode {int(f['custom_mode'])}")
            return
        why = self.set_mode(mode)
        if why:
            self.status(codec.MAV_SEVERITY_WARNING, why)

    def param_msg(self, name: str) -> Msg:
        d = self.p.defs[name]
        ptype = self.pers.param_type(d.ptype)
        return codec.param_value(name, self.pers.encode_param(self.p[name], ptype), ptype, len(self.p),
                                 self.p.index[name])

    def _on_param_request_list(self, f, s, c, peer) -> None:
        if self._for_us(int(f["target_system"]), int(f["target_component"])):
            self.param_queue.append((peer, list(self.p.names)))

    def _on_param_request_read(self, f, s, c, peer) -> None:
        if not self._for_us(int(f["target_system"]), int(f["target_component"])):
            return
        idx = int(f["param_index"])
        name = self.p.names[idx] if 0 <= idx < len(self.p) else codec.param_id_text(f["param_id"])
        if idx >= len(self.p) or name not in self.p:
            self.counters.ignored += 1
            return
        self.send(self.param_msg(name), peer)

    def _on_param_set(self, f, s, c, peer) -> None:
        v = codec.decode_param_set(f)
        if not self._for_us(v.target_system, v.target_component):
            return
        if v.param_id not in self.p:
            self.counters.ignored += 1
            self.status(codec.MAV_SEVERITY_WARNING, f"Param {v.param_id}: unknown")
            return
        ptype = self.pers.param_type(self.p.defs[v.param_id].ptype)
        value = self.pers.decode_param(v.value, ptype if v.param_type == 0 else v.param_type)
        why = self.p.set(v.param_id, value)
        if why:
            self.counters.invalid += 1
            self.status(codec.MAV_SEVERITY_WARNING, f"Param {why}")
        self.send(self.param_msg(v.param_id), None)  # echo the value now held, to everyone

    # -- mission ------------------------------------------------------------------
    def _on_mission_count(self, f, s, c, peer) -> None:
        if self._for_us(int(f["target_system"]), int(f["target_component"])):
            self.mission.on_count(f, peer, s, c, self.t)

    def _on_mission_item_int(self, f, s, c, peer) -> None:
        if self._for_us(int(f["target_system"]), int(f["target_component"])):
            self.mission.on_item(codec.decode_mission_item(f, True), peer, self.t)

    def _on_mission_item(self, f, s, c, peer) -> None:
        if self._for_us(int(f["target_system"]), int(f["target_component"])):
            self.mission.on_item(codec.decode_mission_item(f, False), peer, self.t)

    def _on_mission_request_list(self, f, s, c, peer) -> None:
        if self._for_us(int(f["target_system"]), int(f["target_component"])):
            self.mission.on_request_list(f, peer, s, c)

    def _on_mission_request_int(self, f, s, c, peer) -> None:
        if self._for_us(int(f["target_system"]), int(f["target_component"])):
            self.mission.on_request(f, peer, s, c, True)

    def _on_mission_request(self, f, s, c, peer) -> None:
        if self._for_us(int(f["target_system"]), int(f["target_component"])):
            self.mission.on_request(f, peer, s, c, False)

    def _on_mission_clear_all(self, f, s, c, peer) -> None:
        if self._for_us(int(f["target_system"]), int(f["target_component"])):
            self.mission.on_clear(f, peer, s, c)

    def _on_mission_set_current(self, f, s, c, peer) -> None:
        if self._for_us(int(f["target_system"]), int(f["target_component"])):
            if self.mission.set_current(int(f["seq"])):
                self._auto = _AutoState()
                self.send(codec.mission_current(self.mission.current, len(self.mission.items)), None)

    def _on_request_data_stream(self, f, s, c, peer) -> None:
        if self._for_us(int(f["target_system"]), int(f["target_component"])):
            self._data_stream(int(f["req_stream_id"]), int(f["req_message_rate"]), int(f["start_stop"]), peer)

    def _on_ftp(self, f, s, c, peer) -> None:
        if int(f["target_system"]) not in (0, self.sysid):
            self.counters.wrong_target += 1
            return
        self.send(codec.ftp_nak(f["payload"], s, c), peer)

    def _on_timesync(self, f, s, c, peer) -> None:
        if int(f["tc1"]) == 0:  # a request: answer with our time (sim time, ns)
            self.send(codec.timesync(int(self.t * 1e9), int(f["ts1"])), peer)

    _handlers: dict[str, Callable] = {}

    # ------------------------------------------------------------------ per tick
    def update(self, t: float, dt: float) -> PilotCommand:
        self.t = t
        self.mission.update(t)
        self._failsafes()
        cmd = self._command_for_mode(dt) if self.armed else PilotCommand()
        if not self.armed:
            self.pc.reset()
        self.cmd = cmd
        return cmd

    def after_step(self, state: VehicleState) -> None:
        self.state = state
        was = self.landed
        on_ground = state.on_ground or (state.pos_ned_m[2] >= -0.02 and abs(state.vel_ned_m_s[2]) < 0.1
                                        and self.cmd.thrust_norm < self.model.hover_thrust_norm)
        if on_ground and not was:
            self._landed_since = self.t
        self.landed = on_ground
        if not on_ground:
            self._idle_since = None
        settled = on_ground and self.t - self._landed_since >= LANDED_SETTLE_S
        if self.armed and settled:
            if self.mode == Mode.LAND or (self.mode == Mode.RTL and self._rtl_phase == 3) or self._auto.landing:
                self.disarm(reason=" (landed)")
                self._auto.landing = False
            elif self.cmd.thrust_norm == 0.0:
                if self._idle_since is None:
                    self._idle_since = self.t
                delay = self.p["DISARM_DELAY"]
                if delay > 0 and self.t - self._idle_since >= delay:
                    self.disarm(reason=" (landed, idle)")
            else:
                self._idle_since = None

    def _failsafes(self) -> None:
        if not self.armed:
            return
        # RC loss in a stick mode
        if self.mode in STICK_MODES and self.stick_input() is None:
            if not self.rc_failsafe:
                self.rc_failsafe = True
                self.status(codec.MAV_SEVERITY_CRITICAL, "Failsafe: RC lost")
                if self.landed:
                    self.disarm(force=True, reason=" (RC failsafe on ground)")
                else:
                    self._failsafe_action(int(self.p["FS_RC_ACT"]))
        elif self.rc_failsafe and self.stick_input() is not None:
            self.rc_failsafe = False
        # setpoint loss in GUIDED / OFFBOARD
        sp = self.setpoint
        if self.mode in (Mode.GUIDED, Mode.GUIDED_NOGPS) and sp is not None and not self.target_failsafe:
            times_out = self.pers.name == "px4" or sp.kind in ("velocity", "attitude")
            if times_out and self.t - sp.t > self.target_timeout_s():
                self.target_failsafe = True
                self.status(codec.MAV_SEVERITY_WARNING, "Failsafe: setpoint timeout")
                act = int(self.p["FS_TGT_ACT"])
                if act == P.FS_LAND:
                    self.set_mode(Mode.LAND)
                elif self.pers.name == "px4":
                    self.set_mode(Mode.HOLD)
                elif sp.kind == "attitude":  # ArduPilot: level, hold altitude, stay in GUIDED
                    n, e, d = self.state.pos_ned_m
                    self.setpoint = Setpoint("level", self.t, PositionTarget((NAN, NAN, d), (0.0, 0.0, 0.0), NAN))
                    self.target_failsafe = False
                elif any(x != x for x in sp.target.pos_ned_m) and any(sp.target.vel_ned_m_s):
                    # ArduPilot: a velocity command that is not renewed stops the vehicle...
                    stop = PositionTarget((NAN, NAN, NAN), (0.0, 0.0, 0.0), sp.target.yaw_rad)
                    self.setpoint = Setpoint("velocity", self.t, stop)
                    self.target_failsafe = False
                else:  # ...and, stopped, it holds where it is
                    self.setpoint = Setpoint("position", self.t, self._here_target())
                    self.target_failsafe = False
        # GCS heartbeat loss
        act = int(self.p["FS_GCS_ACT"])
        if act != P.FS_NONE and self.last_gcs_heartbeat is not None and not self.gcs_failsafe:
            if self.t - self.last_gcs_heartbeat > self.p["FS_GCS_TIMEOUT"]:
                self.gcs_failsafe = True
                self.status(codec.MAV_SEVERITY_CRITICAL, "Failsafe: GCS heartbeat lost")
                if self.landed:
                    self.disarm(force=True, reason=" (GCS failsafe on ground)")
                else:
                    self._failsafe_action(act)

    def check_battery(self, remaining_frac: float) -> None:
        """Battery failsafe (once per flight): STATUSTEXT, then BATT_FS_LOW_ACT when airborne."""
        low = self.p["BATT_LOW_PCT"]
        if self.batt_failsafe or not self.armed or low <= 0.0 or 100.0 * remaining_frac >= low:
            return
        self.batt_failsafe = True
        self.status(codec.MAV_SEVERITY_CRITICAL, f"Failsafe: battery low ({100.0 * remaining_frac:.0f}% left)")
        if not self.landed:
            self._failsafe_action(int(self.p["BATT_FS_LOW_ACT"]))

    def model_fault(self) -> None:
        """The model produced a non-finite state (the emulator reset it to the last good one):
        say so and make the vehicle safe -- land when flying, disarm on the ground."""
        if not self.model_fault_active:
            self.model_fault_active = True
            self.status(codec.MAV_SEVERITY_CRITICAL, "Model fault: non-finite state, model reset")
        if self.armed and self.landed:
            self.disarm(force=True, reason=" (model fault)")
        elif self.armed and self.mode != Mode.LAND:
            self.set_mode(Mode.LAND, " (model fault)")

    def _failsafe_action(self, act: int) -> None:
        if act == P.FS_HOLD:
            if self.pers.name == "ardupilot" and self.stick_input() is None and not self.rc_failsafe:
                # LOITER is a stick mode: with no RC it would fall straight into the RC
                # failsafe (and land). Hold here in GUIDED instead, as ArduPilot's BRAKE does.
                # (Already in RC failsafe, LOITER holds on centred sticks.)
                self.set_mode(Mode.GUIDED, " (failsafe hold)")
                self.setpoint = Setpoint("position", self.t, self._here_target())
            else:
                self.set_mode(self.pers.hold_mode(), " (failsafe)")
        elif act == P.FS_LAND:
            self.set_mode(Mode.LAND, " (failsafe)")
        elif act == P.FS_RTL:
            self.set_mode(Mode.RTL, " (failsafe)")

    # ------------------------------------------------------------------ flight modes


_QUIET = frozenset({"PARAM_VALUE", "MISSION_ACK", "COMMAND_ACK", "GPS_RAW_INT", "ATTITUDE", "SYS_STATUS",
                    "RADIO_STATUS", "STATUSTEXT", "SYSTEM_TIME"})

Vehicle._handlers = {
    "HEARTBEAT": Vehicle._on_heartbeat,
    "RC_CHANNELS_OVERRIDE": Vehicle._on_rc_override,
    "MANUAL_CONTROL": Vehicle._on_manual_control,
    "SET_ATTITUDE_TARGET": Vehicle._on_attitude_target,
    "SET_POSITION_TARGET_LOCAL_NED": Vehicle._on_position_target,
    "SET_MODE": Vehicle._on_set_mode,
    "COMMAND_LONG": Vehicle._on_command_long,
    "COMMAND_INT": Vehicle._on_command_int,
    "PARAM_REQUEST_LIST": Vehicle._on_param_request_list,
    "PARAM_REQUEST_READ": Vehicle._on_param_request_read,
    "PARAM_SET": Vehicle._on_param_set,
    "MISSION_COUNT": Vehicle._on_mission_count,
    "MISSION_ITEM_INT": Vehicle._on_mission_item_int,
    "MISSION_ITEM": Vehicle._on_mission_item,
    "MISSION_REQUEST_LIST": Vehicle._on_mission_request_list,
    "MISSION_REQUEST_INT": Vehicle._on_mission_request_int,
    "MISSION_REQUEST": Vehicle._on_mission_request,
    "MISSION_CLEAR_ALL": Vehicle._on_mission_clear_all,
    "MISSION_SET_CURRENT": Vehicle._on_mission_set_current,
    "REQUEST_DATA_STREAM": Vehicle._on_request_data_stream,
    "FILE_TRANSFER_PROTOCOL": Vehicle._on_ftp,
    "TIMESYNC": Vehicle._on_timesync,
}

