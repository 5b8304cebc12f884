"""`kind: augmented`: a base model plus named physical effects (models/effects.py).

The discrepancy workflow writes these: the base model (embedded, so the file stands alone),
the effects it found with their fitted parameters, and the evidence for them. Loading one
gives the base model's own class built with the effects (every model implements
`with_effects`), so an augmented model is still a plain `VehicleModel`.
"""

from __future__ import annotations

from typing import Any

from models import frames
from models.effects import Effect, EffectContext, EffectSet, apply_forces, effects_from_list
from models.schema import check_document, open_document
from models.vehicle import GRAVITY_M_S2, PilotCommand, VehicleState

KIND = "augmented"
SCHEMA_VERSION = 1


class AugmentedVehicle:
    """Namespace for the augmented file format; instances are the base model's class."""

    @staticmethod
    def build(base_doc: dict[str, Any], effects: tuple[Effect, ...], source: str = "<dict>"):
        from models.loader import model_class  # late: loader maps kinds to classes

        check_document(base_doc, f"{source}: base")
        if base_doc["kind"] == KIND:
            base = AugmentedVehicle.from_dict(base_doc, source)
        else:
            base = model_class(base_doc["kind"], source).from_dict(base_doc, f"{source} (base)")
        if not hasattr(base, "with_effects"):
            if not reanchor(base, base.state.pos_ned_m, base.state.vel_ned_m_s, base.state.euler_rad[2]):
                raise TypeError(f"{source}: a {base_doc['kind']} model cannot take effects")
            base = EffectOverlay(base)
        return base.with_effects(effects)

    @staticmethod
    def from_dict(doc: dict[str, Any], source: str = "<dict>"):
        top = open_document(doc, source, KIND, SCHEMA_VERSION)
        top.get_str("name", "augmented")
        base_doc = top.get_any("base")
        effects = effects_from_list(top.get_any("effects"), source)
        top.get_any("evidence", {})  # free-form provenance written by the discrepancy workflow
        top.done()
        if not isinstance(base_doc, dict):
            raise top.error("base", "must be a model mapping (kind, schema_version, ...)")
        return AugmentedVehicle.build(base_doc, effects, source)

    @staticmethod
    def to_dict(base_doc: dict[str, Any], effects: tuple[Effect, ...], name: str = "augmented",
                evidence: dict[str, Any] | None = None) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": KIND, "schema_version": SCHEMA_VERSION, "name": name, "base": base_doc,
                             "effects": [e.to_dict() for e in effects]}
        if evidence:
            d["evidence"] = evidence
        return d


def reanchor(model, pos_ned_m: tuple, vel_ned_m_s: tuple, yaw_rad: float) -> bool:
    """Move a model's position, velocity and heading, keeping roll, pitch, rates, controller
    and actuator state (these are the integrals that drift when a model is flown open loop on
    a flight's commands; a full `reset` would also clear the autopilot's integrators).
    Uses the model's own `reanchor`; False when it has none."""
    if not hasattr(model, "reanchor"):
        return False
    model.reanchor(tuple(float(v) for v in pos_ned_m), tuple(float(v) for v in vel_ned_m_s), float(yaw_rad))
    return True


class EffectOverlay:
    """Effects for a model whose translation is kinematic (its acceleration follows from its
    attitude and thrust alone, as in the hybrid model) and which has no `with_effects`.

    The overlay filters the commands through the command-side effects, lets the inner model
    step, adds the force effects' acceleration (thrust scale along its thrust axis, extra
    world acceleration) at the overlay's own position and velocity, integrates those, and puts
    the inner model's translation back in step (so its ground contact sees the true height).
    Implements models.vehicle.VehicleModel.
    """

    def __init__(self, inner, effects: tuple[Effect, ...] = ()):
        self.inner = inner
        self.effects = EffectSet(tuple(effects))
        self._g = GRAVITY_M_S2
        self._state = inner.state

    @property
    def hover_thrust_norm(self) -> float:
        return self.inner.hover_thrust_norm

    @property
    def state(self) -> VehicleState:
        return self._state

    def with_effects(self, effects: tuple[Effect, ...]) -> "EffectOverlay":
        return EffectOverlay(self.inner, self.effects.effects + tuple(effects))

    def reset(self, initial_state: VehicleState | None = None) -> VehicleState:
        self.effects.reset()
        self._state = self.inner.reset(initial_state)
        return self._state

    def reanchor(self, pos_ned_m: tuple, vel_ned_m_s: tuple, yaw_rad: float) -> None:
        reanchor(self.inner, pos_ned_m, vel_ned_m_s, yaw_rad)
        self._state = self.inner.state

    def step(self, cmd: PilotCommand, dt: float) -> VehicleState:
        prev = self._state
        if self.effects.filters:
            cmd = self.effects.filter_command(cmd, dt)
        s = self.inner.step(cmd, dt)
        force = self.effects.force_effects
        if not force or s.on_ground:
            self._state = s
            return s
        g = self._g
        ax, ay, az = s.acc_ned_m_s2
        f_body = frames.quat_rotate_inv(s.q_wxyz, (ax, ay, az - g))
        a_t = -f_body[2]
        scale, extra = apply_forces(force, EffectContext(prev.pos_ned_m, prev.vel_ned_m_s, s.q_wxyz, a_t))
        if scale != 1.0:
            tx, ty, tz = frames.quat_rotate(s.q_wxyz, (0.0, 0.0, -a_t * (scale - 1.0)))
            ax, ay, az = ax + tx, ay + ty, az + tz
        ax, ay, az = ax + extra[0], ay + extra[1], az + extra[2]
        (x, y, z), (vx, vy, vz) = prev.pos_ned_m, prev.vel_ned_m_s
        pos = (x + (vx + 0.5 * ax * dt) * dt, y + (vy + 0.5 * ay * dt) * dt, z + (vz + 0.5 * az * dt) * dt)
        vel = (vx + ax * dt, vy + ay * dt, vz + az * dt)
        reanchor(self.inner, pos, vel, s.euler_rad[2])
        acc = (ax, ay, az)
        self._state = self.inner.state._replace(
            pos_ned_m=pos, vel_ned_m_s=vel, acc_ned_m_s2=acc,
            specific_force_frd_m_s2=frames.quat_rotate_inv(s.q_wxyz, (ax, ay, az - g)))
        return self._state
