"""The vehicle-model seam: a model takes a pilot command and returns the vehicle state.

Every model the emulator can fly (the physics vehicle, the hybrid identified model, an
augmented model) implements `VehicleModel`. The emulator and the ground tools depend on
this module only, never on a concrete model.

Units are SI; the world frame is local NED, the body frame FRD (see models.frames).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

from models import frames

GRAVITY_M_S2 = 9.80665


class PilotCommand(NamedTuple):
    """The four inputs the thesis identifies (what a pilot or an attitude target sets).

    thrust_norm is the normalised collective thrust 0..1, as MAVLink's SET_ATTITUDE_TARGET
    and PX4's attitude setpoint carry it; each model documents its map to newtons and
    exposes `hover_thrust_norm` (ArduPilot's MOT_THST_HOVER) so controllers can use it.
    """

    roll_ref_rad: float = 0.0
    pitch_ref_rad: float = 0.0
    yaw_rate_ref_rad_s: float = 0.0
    thrust_norm: float = 0.0


class VehicleState(NamedTuple):
    """What a model reports after a step (a snapshot; sensors read this, never the model)."""

    pos_ned_m: frames.Vec3 = (0.0, 0.0, 0.0)
    vel_ned_m_s: frames.Vec3 = (0.0, 0.0, 0.0)
    acc_ned_m_s2: frames.Vec3 = (0.0, 0.0, 0.0)  # kinematic acceleration (no gravity)
    q_wxyz: frames.Quat = frames.QUAT_IDENTITY  # body FRD -> world NED
    omega_frd_rad_s: frames.Vec3 = (0.0, 0.0, 0.0)
    specific_force_frd_m_s2: frames.Vec3 = (0.0, 0.0, -GRAVITY_M_S2)  # accelerometer
    thrust_n: float = 0.0  # collective rotor thrust along -z body
    rotor_rad_s: tuple[float, ...] = ()  # empty when the model has no rotors
    on_ground: bool = True

    @property
    def euler_rad(self) -> frames.Vec3:
        """(roll, pitch, yaw), ZYX."""
        return frames.euler_from_quat(self.q_wxyz)

    @property
    def euler_rates_rad_s(self) -> frames.Vec3:
        return frames.euler_rates_from_body_rates(self.euler_rad, self.omega_frd_rad_s)


@runtime_checkable
class VehicleModel(Protocol):
    """A flyable model. `step` advances by dt seconds under a held pilot command."""

    @property
    def hover_thrust_norm(self) -> float:
        """Normalised thrust that balances gravity at level attitude."""
        ...

    @property
    def state(self) -> VehicleState: ...

    def reset(self, initial_state: VehicleState | None = None) -> VehicleState: ...

    def step(self, cmd: PilotCommand, dt: float) -> VehicleState: ...
