"""Rotor mixing (thesis eq. 9, written in FRD) and its inverse with saturation.

FRD torques from squared rotor speeds s_i = Ω_i² (rotor 1 front, 2 right, 3 rear, 4 left):
  T = b (s1 + s2 + s3 + s4)      collective thrust, along -z body
  L = b l (s4 - s2)              roll: left rotor up -> right side down (+roll)
  M = b l (s1 - s3)              pitch: front rotor up -> nose up (+pitch)
  N = d (s1 + s3 - s2 - s4)      yaw: reaction of the CCW rotors 1, 3 turns the nose right
(The thesis writes U3 and U4 in its z-up body frame, where they carry the opposite sign.)
"""

from __future__ import annotations

import math

from models.quad_params import QuadParams


def mix(rotor_sq: tuple[float, float, float, float], p: QuadParams) -> tuple[float, float, float, float]:
    """Squared rotor speeds [rad²/s²] -> (T [N], L, M, N [N m])."""
    s1, s2, s3, s4 = rotor_sq
    b, bl = p.thrust_coeff_n_s2, p.thrust_coeff_n_s2 * p.arm_length_m
    return (b * (s1 + s2 + s3 + s4), bl * (s4 - s2), bl * (s1 - s3), p.drag_coeff_n_m_s2 * (s1 + s3 - s2 - s4))


def _fit_scale(base: tuple[float, ...], part: tuple[float, ...], lo: float, hi: float) -> float:
    """Largest k in [0, 1] with lo <= base_i + k part_i <= hi for every rotor."""
    # min/max spelled out (min(a, b) is `b if b < a else a`, max(a, b) is `b if b > a else a`,
    # NaN and ±0 alike): this runs twice per tick
    k = 1.0
    for b_i, d in zip(base, part):
        if d > 0.0 and b_i + d > hi:
            m = (hi - b_i) / d
            m = m if m > 0.0 else 0.0
            k = m if m < k else k
        elif d < 0.0 and b_i + d < lo:
            m = (lo - b_i) / d
            m = m if m > 0.0 else 0.0
            k = m if m < k else k
    return k


def allocate(thrust_n: float, roll_nm: float, pitch_nm: float, yaw_nm: float,
             p: QuadParams) -> tuple[float, float, float, float]:
    """Inverse of `mix`: rotor speed commands [rad/s] within the rotor limits.

    Priority when the demand does not fit: roll/pitch first (the vehicle must stay upright;
    collective thrust is shifted only if roll/pitch cannot fit around it at all), then
    collective thrust, and yaw is given up first: it is scaled down while thrust is kept.
    """
    # (Ω_min², Ω_max², 4 b, 2 b l, 4 d), computed once per params; min(max(v, a), b) below
    # is written as conditionals, as in _fit_scale
    lo, hi, b4, bl2, d4 = p.mixer_terms
    t = thrust_n / b4
    t = lo if lo > t else t
    t = hi if hi < t else t
    r, q = roll_nm / bl2, pitch_nm / bl2
    rp = (q, -r, -q, r)
    # Roll/pitch span; if it does not fit around t, move t (thrust) inside the band first.
    span_hi, span_lo = max(rp), min(rp)
    if span_hi - span_lo <= hi - lo:
        a, b = lo - span_lo, hi - span_hi
        t = a if a > t else t
        t = b if b < t else t
    k = _fit_scale((t, t, t, t), rp, lo, hi)
    p1, p2, p3, p4 = rp
    base = (t + k * p1, t + k * p2, t + k * p3, t + k * p4)
    y = yaw_nm / d4
    ky = _fit_scale(base, (y, -y, y, -y), lo, hi)
    out = []
    for v in (base[0] + ky * y, base[1] - ky * y, base[2] + ky * y, base[3] - ky * y):
        v = lo if lo > v else v
        out.append(math.sqrt(hi if hi < v else v))
    return tuple(out)  # type: ignore[return-value]
