"""The autopilot's facade: arming, mode changes, the per-tick update, and the plumbing the
modes, failsafes and handlers share (parameters, sticks, mission store, position controller).

It talks to the outside through `send(msg, peer)` (peer None = every peer) and decoded
messages; it never sees sockets or pymavlink. Each tick the emulator calls
`handle(inbound)` for what arrived, then `update(t, dt)` for the pilot command the model
flies, then `after_step(state)`.

Where things are: the state (one dataclass) and the flight modes in sitl/modes/, failsafes
in sitl/failsafe.py, inbound messages in sitl/handlers.py, COMMAND_LONG/INT in
sitl/commands.py, what differs between ArduPilot and PX4 in sitl/personality.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Callable

from models import frames
from models.pid import PidGains
from models.position import PositionController, PositionGains, PositionTarget
from models.vehicle import PilotCommand, VehicleModel, VehicleState
from sitl import codec, failsafe, mission, params as P
from sitl.codec import Msg, Reject
from sitl.handlers import HANDLERS, QUIET
from sitl.modes import MODES
from sitl.modes.base import LANDED_SETTLE_S
from sitl.modes.state import AutopilotState, Setpoint, SetpointKind  # noqa: F401 (re-exported)
from sitl.personality import STICK_MODES, Mode, Personality
from sitl.rc import N_CHANNELS as RC_CHANNELS, RcReceiver
from sitl.statustext import StatusText
from sitl.sticks import Sticks

# on the ground: within this of the home plane [m] and slower than this vertically [m/s] with
# less than hover thrust (the plant's contact model reports on_ground itself; this catches
# the vehicle resting on the ground plane between contact steps)
LANDED_ALT_M = 0.02
LANDED_VZ_M_S = 0.1
PREARM_THROTTLE_MAX = 0.1  # stick modes arm only with the throttle this low (0..1; ArduPilot "Throttle too high")
PREARM_LEAN_MAX_DEG = 25.0  # ArduPilot's pre-arm attitude check (AHRS leaning more than 25 deg)
# Failsafe and battery checks run at this rate, not every tick: their timeouts are 0.5 s and
# more, and ArduCopter likewise reads its battery monitor at 10 Hz and checks the GCS link in a
# slow loop (AP_BattMonitor::read, failsafe_gcs_check). At 400 Hz they were ~8 % of a tick.
FAILSAFE_CHECK_HZ = 10.0
REJECT_TEXT_PERIOD_S = 1.0  # at most one "Rejected: ..." STATUSTEXT per this much simulated time


@dataclass
class Counters:
    wrong_target: int = 0
    invalid: int = 0  # decodable but unusable values (NaN, bad quaternion, range)
    ignored: int = 0  # valid but not accepted in the current mode
    unsupported: int = 0  # messages we do not handle


class Vehicle:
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
        self.on_message_interval = on_message_interval
        self.on_request_message = on_request_message
        self.on_data_stream = on_data_stream
        self.params_file = params_file
        self.counters = Counters()
        self._rcmap_names = P.rcmap_names(personality.name)
        self.sticks = Sticks()
        self.rc = RcReceiver()
        self._rc_ranges: list[tuple[int, int, int]] = []  # (RCn_MIN, RCn_TRIM, RCn_MAX), set at boot
        self._texts = StatusText()
        self.mission = mission.MissionStore(send)
        self.pc = PositionController(self._position_gains())
        self.s = AutopilotState(mode=personality.initial_mode, vehicle=model.state)
        self.param_queue: list[tuple[Any, list[str]]] = []  # PARAM_REQUEST_LIST replies, paced
        params.observers.append(self._param_changed)
        self.checks_due = True  # this tick runs the failsafe checks (FAILSAFE_CHECK_HZ)
        self._ticks_to_checks = 0

    def boot(self) -> None:
        """Enter the boot mode once the parameters are final (ArduPilot INITIAL_MODE)."""
        if "INITIAL_MODE" in self.p:
            mode = self.pers.decode_mode(int(self.p["INITIAL_MODE"]))
            if mode is not None and mode != Mode.AUTO:
                self.s.mode = mode
        self._configure_receiver()
        self.rc.tick(0.0)

    # ------------------------------------------------------------------ helpers
    @property
    def state(self) -> VehicleState:
        return self.s.vehicle

    @state.setter
    def state(self, value: VehicleState) -> None:
        self.s.vehicle = value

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
        elif name in ("SIM_RC_FAIL", self._rcmap_names[2]) or (name.startswith("RC") and name[2].isdigit()):
            self._configure_receiver()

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
        """A STATUSTEXT to everyone; longer than 50 characters it goes out in chunks."""
        for m in self._texts.messages(sev, text):
            self.send(m, None)

    @property
    def rcmap(self) -> tuple[int, int, int, int]:
        p = self.p
        r, pi, t, y = self._rcmap_names
        return (int(p[r]), int(p[pi]), int(p[t]), int(p[y]))

    def _configure_receiver(self) -> None:
        p = self.p
        thr = int(p[self._rcmap_names[2]])
        self._rc_ranges = [(int(p[f"RC{c}_MIN"]), int(p[f"RC{c}_TRIM"]), int(p[f"RC{c}_MAX"]))
                           for c in range(1, RC_CHANNELS + 1)]
        self.rc.configure(int(p["SIM_RC_FAIL"]), [int(p[f"RC{c}_TRIM"]) for c in range(1, RC_CHANNELS + 1)], thr,
                          int(p[f"RC{thr}_MIN"]))

    def _receiver(self, channel: int) -> int | None:
        return self.rc.value(channel, self.s.t, self.p[self.pers.rc_loss_timeout_param])

    def stick_input(self):
        """The pilot's sticks (overrides over the receiver), or None: no RC (RC failsafe)."""
        return self.sticks.read(self.rcmap, self.s.t, self.p["RC_OVERRIDE_TIME"], self._receiver,
                                self.p[self.pers.rc_fs_thr_param], self._rc_ranges)

    def rc_pwm(self) -> list[int]:
        """RC_CHANNELS: the 16 channels the autopilot reads now (0 = no value), [] when none."""
        pwm = self.sticks.pwm_all(self.s.t, self.p["RC_OVERRIDE_TIME"], RC_CHANNELS, self._receiver)
        return pwm if any(pwm) else []

    def pilot_overriding(self) -> bool:
        """A ground station is flying the sticks: the throttle override is live."""
        return self.sticks.override(self.rcmap[2], self.s.t, self.p["RC_OVERRIDE_TIME"]) is not None

    def throttle_pwm(self) -> int | None:
        return self.sticks.value(self.rcmap[2], self.s.t, self.p["RC_OVERRIDE_TIME"], self._receiver)

    def here_target(self, yaw: float | None = None) -> PositionTarget:
        s = self.state
        return PositionTarget(pos_ned_m=s.pos_ned_m, vel_ned_m_s=(0.0, 0.0, 0.0),
                              yaw_rad=s.euler_rad[2] if yaw is None else yaw)

    def takeoff_alt_m(self) -> float:
        return self.p[self.pers.takeoff_alt_param]

    def target_timeout_s(self) -> float:
        return self.p[self.pers.target_timeout_param]

    def setpoint_fresh(self) -> bool:
        sp = self.s.setpoint
        return sp is not None and self.s.t - sp.t <= self.target_timeout_s()

    def landed_state(self) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        if self.s.landed:
            return codec.MAV_LANDED_STATE_ON_GROUND
        return MODES[self.s.mode].landed_state(self)

    # ------------------------------------------------------------------ modes
    def set_mode(self, mode: Mode, reason: str = "") -> str | None:
        """Enter a mode; returns why not, or None."""
        s = self.s
        if mode == Mode.AUTO and not any(i.command in mission.NAV_COMMANDS for i in self.mission.items):
            return "AUTO: mission has no navigation items"
        if self.pers.offboard_needs_stream and mode == Mode.GUIDED and not self.setpoint_fresh():
            return "OFFBOARD: no recent setpoint"
        if mode == Mode.TAKEOFF and not s.armed:
            return "TAKEOFF: not armed"
        old = s.mode
        s.mode = mode
        s.hold = None
        s.target_failsafe = False
        self.pc.reset()
        MODES[mode].enter(self, old)
        if old != mode:
            s.mode_changed = True
            self.status(codec.MAV_SEVERITY_INFO, f"Mode {self.pers.mode_label(mode)}{reason}")
        return None

    # ------------------------------------------------------------------ arming
    def prearm_problems(self) -> list[str]:
        """Why arming is refused, as ArduPilot words it ("Arm: Mode not armable",
        "PreArm: Throttle too high", ...)."""
        out = []
        mode = self.s.mode
        if mode in (Mode.RTL, Mode.LAND) or (mode == Mode.AUTO and not self.pers.auto_armable):
            out.append("Arm: Mode not armable")
        if mode in STICK_MODES:
            sticks = self.stick_input()
            if self.throttle_pwm() is None:
                out.append("PreArm: RC not found")
            elif sticks is None:
                out.append("PreArm: Throttle below failsafe")
            elif sticks.throttle > PREARM_THROTTLE_MAX:
                out.append("PreArm: Throttle too high")
        roll, pitch, _ = self.state.euler_rad
        if math.hypot(roll, pitch) > math.radians(PREARM_LEAN_MAX_DEG):
            out.append("PreArm: Leaning")
        return out

    def arm(self, force: bool) -> str | None:
        s = self.s
        if s.armed:
            return None
        problems = [] if force or not self.p["ARMING_CHECK"] else self.prearm_problems()
        if problems:
            return problems[0]
        s.armed = True
        s.idle_since = s.t
        s.flying_intent = False
        self.pc.reset()
        s.mode_changed = True
        self.status(codec.MAV_SEVERITY_INFO, "Arming motors")
        return None

    def disarm(self, force: bool = False, reason: str = "") -> str | None:
        s = self.s
        if not s.armed:
            return None
        if not force and not s.landed:
            return "Disarm: flying (force disarms in the air)"
        s.armed = False
        s.setpoint = None
        s.flying_intent = False
        s.mode_changed = True
        self.status(codec.MAV_SEVERITY_INFO, f"Disarming motors{reason}")
        return None

    # ------------------------------------------------------------------ input
    def for_us(self, ts: int, tc: int | None = None) -> bool:
        if ts not in (0, self.sysid) or (tc is not None and tc not in (0, 1)):
            self.counters.wrong_target += 1
            return False
        return True

    def handle(self, msg: Msg, src_sys: int, src_comp: int, peer) -> None:
        h = HANDLERS.get(msg.name)
        if h is None:
            if msg.name not in QUIET:
                self.counters.unsupported += 1
            return
        try:
            h(self, msg.fields, src_sys, src_comp, peer)
        except Reject as e:
            self._rejected(str(e))
        except (KeyError, TypeError, ValueError, OverflowError) as e:  # malformed fields
            self._rejected(f"{msg.name}: {e}")

    def _rejected(self, why: str) -> None:
        """Count an unusable message and tell the user why (rate-limited: a flood of bad
        packets must not become a flood of STATUSTEXT)."""
        s = self.s
        self.counters.invalid += 1
        s.last_reject = why
        if s.last_reject_text_t is None or s.t - s.last_reject_text_t >= REJECT_TEXT_PERIOD_S:
            s.last_reject_text_t = s.t
            self.status(codec.MAV_SEVERITY_WARNING, f"Rejected: {why}")

    def param_msg(self, name: str) -> Msg:
        d = self.p.defs[name]
        ptype = self.pers.param_type(d.ptype)
        return codec.param_value(name, self.pers.encode_param(self.p[name], ptype), ptype, len(self.p),
                                 self.p.index[name])

    # ------------------------------------------------------------------ per tick
    def update(self, t: float, dt: float) -> PilotCommand:
        s = self.s
        s.t = t
        self.rc.tick(t)
        self.mission.update(t)
        self._ticks_to_checks -= 1
        self.checks_due = self._ticks_to_checks <= 0
        if self.checks_due:
            self._ticks_to_checks = max(1, int(round(1.0 / (FAILSAFE_CHECK_HZ * dt))))
            failsafe.check(self)
        cmd = MODES[s.mode].update(self, dt) if s.armed else PilotCommand()
        if not s.armed:
            self.pc.reset()
        s.cmd = cmd
        return cmd

    def after_step(self, state: VehicleState) -> None:
        s = self.s
        s.vehicle = state
        was = s.landed
        on_ground = state.on_ground or (state.pos_ned_m[2] >= -LANDED_ALT_M and abs(state.vel_ned_m_s[2]) < LANDED_VZ_M_S
                                        and s.cmd.thrust_norm < self.model.hover_thrust_norm)
        if on_ground and not was:
            s.landed_since = s.t
        s.landed = on_ground
        if not on_ground:
            s.idle_since = None
        settled = on_ground and s.t - s.landed_since >= LANDED_SETTLE_S
        if not (s.armed and settled):
            return
        if MODES[s.mode].lands(self):
            self.disarm(reason=" (landed)")
        elif s.cmd.thrust_norm == 0.0:
            if s.idle_since is None:
                s.idle_since = s.t
            delay = self.p["DISARM_DELAY"]
            if delay > 0 and s.t - s.idle_since >= delay:
                self.disarm(reason=" (landed, idle)")
        else:
            s.idle_since = None

    def check_battery(self, remaining_frac: float) -> None:
        failsafe.battery(self, remaining_frac)

    def model_fault(self) -> None:
        failsafe.model_fault(self)


def _delegate(name: str) -> property:
    return property(lambda self: getattr(self.s, name), lambda self, v: setattr(self.s, name, v))


# the state's fields read as the vehicle's own (v.armed, v.mode, v.setpoint, ...): one
# declaration (AutopilotState), one place that holds them
for _f in fields(AutopilotState):
    if _f.name != "vehicle":
        setattr(Vehicle, _f.name, _delegate(_f.name))
