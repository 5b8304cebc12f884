"""The autopilot's own modes with no mission: HOLD (PX4 AUTO_LOITER), TAKEOFF (PX4
AUTO_TAKEOFF: climb to MIS_TAKEOFF_ALT, then HOLD there) and LAND."""

from __future__ import annotations

from typing import TYPE_CHECKING

from models.position import PositionTarget
from models.vehicle import PilotCommand
from sitl import codec
from sitl.modes.base import LANDED_SETTLE_S, HoldHere, descend, fly, ground_idle
from sitl.personality import Mode

if TYPE_CHECKING:
    from sitl.vehicle import Vehicle

TAKEOFF_DONE_M = 0.3  # within this of the takeoff altitude counts as reached


class Hold(HoldHere):
    mode = Mode.HOLD

    def update(self, ap: Vehicle, dt: float) -> PilotCommand:
        tgt = ap.s.hold or ap.here_target()
        if ground_idle(ap, tgt.pos_ned_m[2]):
            return PilotCommand()
        return fly(ap, tgt, dt)


class Takeoff(Hold):
    mode = Mode.TAKEOFF

    def enter(self, ap: Vehicle, old: Mode) -> None:
        n, e, _ = ap.state.pos_ned_m
        ap.s.hold = PositionTarget(pos_ned_m=(n, e, -ap.takeoff_alt_m()), yaw_rad=ap.state.euler_rad[2])
        ap.s.flying_intent = True

    def update(self, ap: Vehicle, dt: float) -> PilotCommand:
        hold = ap.s.hold
        if hold and abs(ap.state.pos_ned_m[2] - hold.pos_ned_m[2]) < TAKEOFF_DONE_M:
            ap.set_mode(Mode.HOLD)
            ap.s.hold = hold  # hold the takeoff altitude, not where the switch happened
        return super().update(ap, dt)

    def landed_state(self, ap: Vehicle) -> int:
        return codec.MAV_LANDED_STATE_TAKEOFF


class Land(HoldHere):
    mode = Mode.LAND

    def update(self, ap: Vehicle, dt: float) -> PilotCommand:
        if ap.s.landed and ap.s.t - ap.s.landed_since >= LANDED_SETTLE_S:
            return PilotCommand()
        hold = ap.s.hold or ap.here_target()
        n, e, _ = hold.pos_ned_m
        return descend(ap, n, e, hold.yaw_rad, dt)

    def landed_state(self, ap: Vehicle) -> int:
        return codec.MAV_LANDED_STATE_LANDING

    def lands(self, ap: Vehicle) -> bool:
        return True
