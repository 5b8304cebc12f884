"""Stick mapping: RC channels (µs) and MANUAL_CONTROL (±1000) -> pilot commands.

What a stick deflection means depends on the autopilot's parameters (maximum tilt, maximum
yaw rate), so it is configuration: defaults match ArduCopter (ANGLE_MAX 30°, about 200°/s
yaw at full stick, channels AETR 1-4, 1000..2000 µs with 1500 trim), and a YAML file of
kind `stick_map` overrides them. Sign conventions (FRD): roll stick right = +roll; pitch
stick forward = nose down = -pitch (ArduPilot expects low PWM for forward, MANUAL_CONTROL
x > 0 is forward); yaw stick right = +yaw rate; throttle 0..1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.schema import Fields, load_document

AXES = ("roll", "pitch", "throttle", "yaw")


@dataclass(frozen=True)
class StickMap:
    roll_channel: int = 1
    pitch_channel: int = 2
    throttle_channel: int = 3
    yaw_channel: int = 4
    pwm_min_us: float = 1000.0
    pwm_trim_us: float = 1500.0
    pwm_max_us: float = 2000.0
    max_tilt_rad: float = math.radians(30.0)
    max_yaw_rate_rad_s: float = math.radians(200.0)
    reversed: tuple[str, ...] = field(default_factory=tuple)  # axes whose sign is flipped

    def channel(self, axis: str) -> int:
        return getattr(self, f"{axis}_channel")

    def sign(self, axis: str) -> float:
        return -1.0 if axis in self.reversed else 1.0

    def from_pwm(self, axis: str, pwm_us: np.ndarray) -> np.ndarray:
        """Command for one axis from channel PWM; 0 and 65535 (unused channel) become NaN."""
        pwm = np.asarray(pwm_us, float)
        pwm = np.where((pwm <= 0) | (pwm >= 65535), np.nan, pwm)
        if axis == "throttle":
            u = (pwm - self.pwm_min_us) / (self.pwm_max_us - self.pwm_min_us)
            if "throttle" in self.reversed:
                u = 1.0 - u
            return np.clip(u, 0.0, 1.0)
        half = np.where(pwm >= self.pwm_trim_us, self.pwm_max_us - self.pwm_trim_us,
                        self.pwm_trim_us - self.pwm_min_us)
        u = np.clip((pwm - self.pwm_trim_us) / half, -1.0, 1.0) * self.sign(axis)
        return u * (self.max_yaw_rate_rad_s if axis == "yaw" else self.max_tilt_rad)

    def from_manual_control(self, axis: str, value: np.ndarray) -> np.ndarray:
        """MANUAL_CONTROL x (forward), y (right), z (thrust 0..1000), r (yaw right)."""
        v = np.asarray(value, float) / 1000.0
        if axis == "throttle":
            return np.clip(1.0 - v if "throttle" in self.reversed else v, 0.0, 1.0)
        v = np.clip(v, -1.0, 1.0) * self.sign(axis)
        if axis == "pitch":
            return -v * self.max_tilt_rad  # stick forward (x > 0) is nose down
        return v * (self.max_yaw_rate_rad_s if axis == "yaw" else self.max_tilt_rad)

    def describe(self) -> dict:
        return {"channels": {a: self.channel(a) for a in AXES}, "pwm_us": [self.pwm_min_us, self.pwm_trim_us,
                self.pwm_max_us], "max_tilt_deg": math.degrees(self.max_tilt_rad),
                "max_yaw_rate_deg_s": math.degrees(self.max_yaw_rate_rad_s), "reversed": list(self.reversed)}


def load_stick_map(path: str | Path) -> StickMap:
    """kind: stick_map, schema_version: 1; keys as StickMap, angles in degrees (*_deg)."""
    doc = load_document(path, "stick_map")
    f = Fields(doc, str(path))
    f.get_str("kind"), f.get_int("schema_version", min=1, max=1)
    d = StickMap()
    rev = f.get_any("reversed", [])
    if not isinstance(rev, list) or any(a not in AXES for a in rev):
        raise f.error("reversed", f"must be a list of axes from {list(AXES)}")
    out = StickMap(
        roll_channel=f.get_int("roll_channel", d.roll_channel, min=1, max=18),
        pitch_channel=f.get_int("pitch_channel", d.pitch_channel, min=1, max=18),
        throttle_channel=f.get_int("throttle_channel", d.throttle_channel, min=1, max=18),
        yaw_channel=f.get_int("yaw_channel", d.yaw_channel, min=1, max=18),
        pwm_min_us=f.get_float("pwm_min_us", d.pwm_min_us, positive=True),
        pwm_trim_us=f.get_float("pwm_trim_us", d.pwm_trim_us, positive=True),
        pwm_max_us=f.get_float("pwm_max_us", d.pwm_max_us, positive=True),
        max_tilt_rad=math.radians(f.get_float("max_tilt_deg", math.degrees(d.max_tilt_rad), positive=True)),
        max_yaw_rate_rad_s=math.radians(f.get_float("max_yaw_rate_deg_s", math.degrees(d.max_yaw_rate_rad_s),
                                                    positive=True)),
        reversed=tuple(rev),
    )
    f.done()
    if not out.pwm_min_us < out.pwm_trim_us < out.pwm_max_us:
        raise f.error("pwm_trim_us", "must lie strictly between pwm_min_us and pwm_max_us")
    return out
