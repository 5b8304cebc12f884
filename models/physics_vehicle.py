"""The physics vehicle: stability controller + mixer + Newton-Euler plant.

This is "the real vehicle with its unknown autopilot" of the thesis: the truth source for
synthetic flights, and a `VehicleModel` the emulator can fly.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from models import frames, plant
from models.effects import Effect, EffectSet, effects_from_list
from models.mixer import allocate
from models.quad_params import QuadParams
from models.schema import open_document
from models.stability import StabilityController, StabilityGains
from models.vehicle import PilotCommand, VehicleState

KIND = "physics"
SCHEMA_VERSION = 1


class PhysicsVehicle:
    """Implements models.vehicle.VehicleModel."""

    def __init__(self, params: QuadParams | None = None, gains: StabilityGains | None = None,
                 name: str = "physics", effects: tuple[Effect, ...] = ()):
        self.params = params or QuadParams()
        self.gains = gains or StabilityGains()
        self.name = name
        # Hidden physical effects (models/effects.py): force terms act inside the plant's
        # derivative, command-side ones filter the pilot command.
        self.effects = EffectSet(effects)
        self.controller = StabilityController(self.params, self.gains)
        self._plant = plant.PlantState()
        self._state = self._snapshot(self._plant)

    # -- VehicleModel -------------------------------------------------------------
    @property
    def hover_thrust_norm(self) -> float:
        return self.params.hover_thrust_norm

    @property
    def state(self) -> VehicleState:
        return self._state

    @property
    def rotor_speed_max_rad_s(self) -> float:  # models.vehicle.RotorLimited
        return self.params.rotor_speed_max_rad_s

    @property
    def plant_state(self) -> plant.PlantState:
        return self._plant

    def reset(self, initial_state: VehicleState | None = None) -> VehicleState:
        """Start at rest on the ground, or at `initial_state` (rotors at hover when airborne)."""
        self.controller.reset()
        self.effects.reset()
        if initial_state is None:
            self._plant = plant.PlantState()
        else:
            airborne = initial_state.pos_ned_m[2] < plant.GROUND_Z_NED_M
            w = self.params.hover_rotor_speed_rad_s if airborne else 0.0
            rotors = tuple(initial_state.rotor_rad_s) if len(initial_state.rotor_rad_s) == 4 else (w, w, w, w)
            self._plant = plant.PlantState(
                tuple(initial_state.pos_ned_m), tuple(initial_state.vel_ned_m_s),
                frames.quat_normalize(tuple(initial_state.q_wxyz)), tuple(initial_state.omega_frd_rad_s),
                rotors)
        self._state = self._snapshot(self._plant)
        return self._state

    def reanchor(self, pos_ned_m: tuple, vel_ned_m_s: tuple, yaw_rad: float) -> None:
        """Move position, velocity and heading (the integrals that drift in open-loop replay),
        keeping roll, pitch, rates, rotor speeds and the controller's state."""
        s = self._plant
        d_yaw = float(yaw_rad) - frames.euler_from_quat(s.q_wxyz)[2]
        q = frames.quat_normalize(frames.quat_mul(frames.quat_from_euler(0.0, 0.0, d_yaw), s.q_wxyz))
        self._plant = s._replace(pos_ned_m=tuple(float(v) for v in pos_ned_m),
                                 vel_ned_m_s=tuple(float(v) for v in vel_ned_m_s), q_wxyz=q)
        self._state = self._snapshot(self._plant)

    def with_effects(self, effects: tuple[Effect, ...]) -> "PhysicsVehicle":
        """A copy of this vehicle with `effects` added to its own."""
        return PhysicsVehicle(self.params, self.gains, self.name, self.effects.effects + tuple(effects))

    def step(self, cmd: PilotCommand, dt: float) -> VehicleState:
        s = self._plant
        if self.effects.filters:
            cmd = self.effects.filter_command(cmd, dt)
        landed = self._state.on_ground  # resting_on_ground(s, params): _state is always s's snapshot
        t, l, m, n = self.controller.update(cmd, s.q_wxyz, s.omega_frd_rad_s, dt, landed)
        rotor_cmd = allocate(t, l, m, n, self.params)
        self._plant = plant.step(s, rotor_cmd, self.params, dt, self.effects.force_effects)
        self._state = self._snapshot(self._plant)
        return self._state

    # -- helpers ------------------------------------------------------------------
    def _snapshot(self, s: plant.PlantState) -> VehicleState:
        acc, thrust, resting = plant.snapshot_terms(s, self.params, self.effects.force_effects)
        f_ned = (acc[0], acc[1], acc[2] - self.params.gravity_m_s2)  # specific force = acceleration - gravity
        # positional (field order: pos, vel, acc, q, omega, specific force, thrust, rotors,
        # on_ground): building it by keyword costs more, once per tick
        return VehicleState(s.pos_ned_m, s.vel_ned_m_s, acc, s.q_wxyz, s.omega_frd_rad_s,
                            frames.quat_rotate_inv(s.q_wxyz, f_ned), thrust, s.rotor_rad_s, resting)

    # -- YAML ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = {"kind": KIND, "schema_version": SCHEMA_VERSION, "name": self.name,
             "params": self.params.to_dict(), "stability": self.gains.to_dict()}
        if self.effects.effects:
            d["effects"] = self.effects.to_list()
        return d

    @classmethod
    def from_dict(cls, doc: dict[str, Any], source: str = "<dict>") -> "PhysicsVehicle":
        top = open_document(doc, source, KIND, SCHEMA_VERSION)
        name = top.get_str("name", "physics")
        params = QuadParams.from_fields(top.get_mapping("params"))
        gains = StabilityGains.from_fields(top.get_mapping("stability"))
        effects = effects_from_list(top.get_any("effects", []), source)
        top.done()
        return cls(params, gains, name, effects)


DEFAULT_MODEL_PATH = Path(__file__).parent / "data" / "physics_default.yaml"
