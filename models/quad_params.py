"""Physical parameters of the truth quadrotor (plus layout, thesis eq. 9).

Rotor numbering (thesis): 1 front, 2 right, 3 rear, 4 left; 1 and 3 spin counter-clockwise
seen from above, 2 and 4 clockwise.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields

from models.schema import Fields
from models.vehicle import GRAVITY_M_S2


@dataclass(frozen=True)
class QuadParams:
    # Defaults: a ~1 kg F450-class quad (450 mm frame, 2212-size motors, 10" props).
    mass_kg: float = 1.0  # F450 with a 3S 2200 mAh pack weighs 1.0-1.2 kg
    ixx_kg_m2: float = 0.0095  # literature F450 identifications give 0.008-0.012
    iyy_kg_m2: float = 0.0095  # symmetric frame
    izz_kg_m2: float = 0.0186  # about twice Ixx for a flat cross
    arm_length_m: float = 0.225  # F450: 450 mm motor-to-motor diagonal
    thrust_coeff_n_s2: float = 5.5e-6  # b: 5.5 N per rotor at 1000 rad/s, thrust/weight 2.2
    drag_coeff_n_m_s2: float = 1.1e-7  # d: d/b = 0.02 m, typical of 10" props
    rotor_speed_min_rad_s: float = 0.0  # motors may stop (disarmed / idle on the ground)
    rotor_speed_max_rad_s: float = 1000.0  # ~9500 rpm at full throttle on 3S
    motor_time_constant_s: float = 0.02  # measured ESC+motor lags are 5-72 ms (DESIGN §6)
    gravity_m_s2: float = GRAVITY_M_S2

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"QuadParams.{f.name} must be a finite number, got {v!r}")
        positive = ("mass_kg", "ixx_kg_m2", "iyy_kg_m2", "izz_kg_m2", "arm_length_m",
                    "thrust_coeff_n_s2", "drag_coeff_n_m_s2", "rotor_speed_max_rad_s", "gravity_m_s2")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"QuadParams.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.rotor_speed_min_rad_s < self.rotor_speed_max_rad_s:
            raise ValueError("QuadParams.rotor_speed_min_rad_s must be in [0, rotor_speed_max_rad_s)")
        if self.motor_time_constant_s < 0.0:
            raise ValueError("QuadParams.motor_time_constant_s must be >= 0")

    # Derived values are cached per instance (the fields are frozen): the plant, mixer and
    # controllers read them every tick. functools.cached_property stores into the instance
    # __dict__, which a frozen dataclass allows; eq, hash, repr and replace use the fields only.
    @functools.cached_property
    def thrust_max_n(self) -> float:
        """Collective thrust with every rotor at full speed."""
        return 4.0 * self.thrust_coeff_n_s2 * self.rotor_speed_max_rad_s**2

    @functools.cached_property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2

    @functools.cached_property
    def hover_thrust_norm(self) -> float:
        return self.mass_kg * self.gravity_m_s2 / self.thrust_max_n

    @functools.cached_property
    def rigid_body_terms(self) -> tuple:
        """The plant derivative's constants: (b, b l, m, g, Ixx, Iyy, Izz, Izz - Iyy, Ixx - Izz,
        Iyy - Ixx, d, 1/τ_motor or None without motor lag)."""
        b, ixx, iyy, izz = self.thrust_coeff_n_s2, self.ixx_kg_m2, self.iyy_kg_m2, self.izz_kg_m2
        tau = self.motor_time_constant_s
        return (b, b * self.arm_length_m, self.mass_kg, self.gravity_m_s2, ixx, iyy, izz, izz - iyy, ixx - izz,
                iyy - ixx, self.drag_coeff_n_m_s2, 1.0 / tau if tau > 0.0 else None)

    @functools.cached_property
    def mixer_terms(self) -> tuple:
        """The mixer's constants: (Ω_min², Ω_max², 4 b, 2 b l, 4 d)."""
        b = self.thrust_coeff_n_s2
        return (self.rotor_speed_min_rad_s**2, self.rotor_speed_max_rad_s**2, 4.0 * b,
                2.0 * (b * self.arm_length_m), 4.0 * self.drag_coeff_n_m_s2)

    @property
    def hover_rotor_speed_rad_s(self) -> float:
        return math.sqrt(self.mass_kg * self.gravity_m_s2 / (4.0 * self.thrust_coeff_n_s2))

    def to_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_fields(cls, fl: Fields) -> "QuadParams":
        kw = {}
        for f in fields(cls):
            required = f.name != "gravity_m_s2"
            kw[f.name] = fl.get_float(f.name, None if required else f.default)
        fl.done()
        try:
            return cls(**kw)
        except ValueError as e:
            # Re-raise as a schema error naming the key (the dataclass names the field).
            name = str(e).split()[0].split(".")[-1]
            raise fl.error(name, str(e).split(" ", 1)[1]) from None
