"""The only frame and rotation code in mavquad.

Conventions used everywhere else:
- world frame: local NED (x north, y east, z down), metres;
- body frame: FRD (x forward, y right, z down);
- quaternions are (w, x, y, z), Hamilton, and rotate body vectors into the world:
  v_world = q ⊗ v_body ⊗ q*;
- Euler angles are ZYX (yaw ψ, then pitch θ, then roll φ), returned as (roll, pitch, yaw).

The thesis writes its equations in NWU world / FLU body; z-up sources (Vicon, ROS) use
ENU or NWU. Converting from those happens here and nowhere else.

Scalar functions take and return plain tuples of floats: they sit in the plant's hot path,
where numpy's per-call overhead would dominate. `*_array` functions are the vectorised
versions for logs (shape (..., 3) or (..., 4)).
"""

from __future__ import annotations

import functools
import math

import numpy as np

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

QUAT_IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)

# ---------------------------------------------------------------- quaternions


def quat_mul(q: Quat, r: Quat) -> Quat:
    """Hamilton product q ⊗ r."""
    w1, x1, y1, z1 = q
    w2, x2, y2, z2 = r
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def quat_conj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def quat_normalize(q: Quat) -> Quat:
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0 or not math.isfinite(n):
        raise ValueError(f"cannot normalise quaternion {q!r}")
    return (w / n, x / n, y / n, z / n)


def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """Rotate v by q: body -> world for an attitude quaternion."""
    w, x, y, z = q
    vx, vy, vz = v
    # v + 2 w (u × v) + 2 u × (u × v), u = (x, y, z): cheaper than two products.
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def quat_rotate_inv(q: Quat, v: Vec3) -> Vec3:
    """Rotate v by q*: world -> body for an attitude quaternion."""
    w, x, y, z = q
    return quat_rotate((w, -x, -y, -z), v)


def quat_from_axis_angle(axis: Vec3, angle_rad: float) -> Quat:
    ax, ay, az = axis
    n = math.sqrt(ax * ax + ay * ay + az * az)
    if n == 0.0:
        return QUAT_IDENTITY
    s = math.sin(0.5 * angle_rad) / n
    return (math.cos(0.5 * angle_rad), ax * s, ay * s, az * s)


# ---------------------------------------------------------------- Euler (ZYX)


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """q = q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ)."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_from_quat(q: Quat) -> Vec3:
    """(roll, pitch, yaw) in rad; pitch clamped at ±90° (gimbal lock)."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(1.0 if s > 1.0 else -1.0 if s < -1.0 else s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def rot_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Mat3:
    """R(Θ) of the thesis (eq. 2): body -> world, ZYX."""
    cf, sf = math.cos(roll_rad), math.sin(roll_rad)
    ct, st = math.cos(pitch_rad), math.sin(pitch_rad)
    cp, sp = math.cos(yaw_rad), math.sin(yaw_rad)
    return (
        (cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
        (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
        (-st, ct * sf, ct * cf),
    )


def euler_from_rot(r: Mat3) -> Vec3:
    """Thesis eq. 37: φ = atan2(r32, r33), θ = atan2(−r31, √(r32²+r33²)), ψ = atan2(r21, r11)."""
    r32, r33, r31 = r[2][1], r[2][2], r[2][0]
    return (
        math.atan2(r32, r33),
        math.atan2(-r31, math.sqrt(r32 * r32 + r33 * r33)),
        math.atan2(r[1][0], r[0][0]),
    )


def rot_from_quat(q: Quat) -> Mat3:
    w, x, y, z = q
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def quat_from_rot(r: Mat3) -> Quat:
    """Shepperd's method (numerically safe branch choice); returns w >= 0."""
    m00, m01, m02 = r[0]
    m10, m11, m12 = r[1]
    m20, m21, m22 = r[2]
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    if q[0] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return quat_normalize(q)


def euler_rates_from_body_rates(euler_rad: Vec3, omega_rad_s: Vec3) -> Vec3:
    """Θ̇ = T(Θ) ω_B (thesis eq. 3); singular at pitch = ±90°."""
    roll, pitch, _ = euler_rad
    p, q, r = omega_rad_s
    sf, cf = math.sin(roll), math.cos(roll)
    ct, tt = math.cos(pitch), math.tan(pitch)
    return (p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct)


def body_rates_from_euler_rates(euler_rad: Vec3, euler_dot_rad_s: Vec3) -> Vec3:
    """ω_B = T(Θ)⁻¹ Θ̇."""
    roll, pitch, _ = euler_rad
    droll, dpitch, dyaw = euler_dot_rad_s
    sf, cf = math.sin(roll), math.cos(roll)
    st, ct = math.sin(pitch), math.cos(pitch)
    return (droll - st * dyaw, cf * dpitch + sf * ct * dyaw, -sf * dpitch + cf * ct * dyaw)


def wrap_pi(angle_rad: float) -> float:
    """Wrap to [-π, π)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


# ---------------------------------------------------------------- axis conventions
# Each pair below is its own inverse; both names exist so call sites read correctly.


def ned_to_nwu(v: Vec3) -> Vec3:
    return (v[0], -v[1], -v[2])


nwu_to_ned = ned_to_nwu


def frd_to_flu(v: Vec3) -> Vec3:
    return (v[0], -v[1], -v[2])


flu_to_frd = frd_to_flu


def enu_to_ned(v: Vec3) -> Vec3:
    return (v[1], v[0], -v[2])


ned_to_enu = enu_to_ned

# Attitude quaternions between conventions: q_ned_frd = q_world ⊗ q_src ⊗ q_body, where the
# fixed rotations map the source axes onto NED / FRD.
_Q_FLU_TO_FRD: Quat = (0.0, 1.0, 0.0, 0.0)  # 180° about x
_Q_NWU_TO_NED: Quat = (0.0, 1.0, 0.0, 0.0)  # 180° about x
_S = math.sqrt(0.5)
_Q_ENU_TO_NED: Quat = (0.0, _S, _S, 0.0)  # 180° about (1, 1, 0)/√2


def _change_attitude_frames(q: Quat, q_world: Quat, q_body: Quat) -> Quat:
    # v_new_world = A v_src_world, v_src_body = B v_new_body  =>  q_new = A ⊗ q ⊗ B
    return quat_mul(quat_mul(q_world, q), quat_conj(q_body))


def quat_nwu_flu_to_ned_frd(q: Quat) -> Quat:
    """Attitude of an FLU body in an NWU world (thesis, Vicon) -> FRD in NED."""
    return _change_attitude_frames(q, _Q_NWU_TO_NED, _Q_FLU_TO_FRD)


def quat_ned_frd_to_nwu_flu(q: Quat) -> Quat:
    return _change_attitude_frames(q, _Q_NWU_TO_NED, _Q_FLU_TO_FRD)


def quat_enu_flu_to_ned_frd(q: Quat) -> Quat:
    """Attitude of an FLU body in an ENU world (ROS, many mocap set-ups) -> FRD in NED."""
    return _change_attitude_frames(q, _Q_ENU_TO_NED, _Q_FLU_TO_FRD)


def quat_ned_frd_to_enu_flu(q: Quat) -> Quat:
    return _change_attitude_frames(q, _Q_ENU_TO_NED, _Q_FLU_TO_FRD)


def euler_nwu_flu_to_ned_frd(euler_rad: Vec3) -> Vec3:
    """Thesis Euler angles (NWU/FLU) -> NED/FRD: roll kept, pitch and yaw negated."""
    return (euler_rad[0], -euler_rad[1], -euler_rad[2])


euler_ned_frd_to_nwu_flu = euler_nwu_flu_to_ned_frd

# ---------------------------------------------------------------- geodetic (WGS-84)

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)  # semi-minor axis
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)  # second eccentricity squared


def _geodetic_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sl, cl = math.sin(lat), math.cos(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sl * sl)
    return (
        (n + alt_m) * cl * math.cos(lon),
        (n + alt_m) * cl * math.sin(lon),
        (n * (1.0 - WGS84_E2) + alt_m) * sl,
    )


def _ecef_to_geodetic(p: Vec3) -> Vec3:
    x, y, z = p
    lon = math.atan2(y, x)
    rho = math.hypot(x, y)
    # start from Bowring's (1976) closed form, within ~1e-15 rad near the surface: the
    # fixed-point iteration then confirms it in one or two steps instead of four or five
    th = math.atan2(z * WGS84_A_M, rho * WGS84_B_M)
    st, ct = math.sin(th), math.cos(th)
    lat = math.atan2(z + WGS84_EP2 * WGS84_B_M * st * st * st, rho - WGS84_E2 * WGS84_A_M * ct * ct * ct)
    for _ in range(6):  # fixed-point iteration: from a coarse start it converges in 4-5 steps
        sl = math.sin(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sl * sl)
        nxt = math.atan2(z + WGS84_E2 * n * sl, rho)
        if nxt == lat:  # a fixed point: the remaining steps would repeat it exactly
            break
        lat = nxt
    sl, cl = math.sin(lat), math.cos(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sl * sl)
    alt = rho / cl - n if abs(cl) > 1e-9 else abs(z) - n * (1.0 - WGS84_E2)
    return (math.degrees(lat), math.degrees(lon), alt)


def _ecef_to_ned_matrix(lat_deg: float, lon_deg: float) -> Mat3:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return ((-sl * co, -sl * so, cl), (-so, co, 0.0), (-cl * co, -cl * so, -sl))


def geodetic_to_ned(lat_deg: float, lon_deg: float, alt_m: float, home: Vec3) -> Vec3:
    """Local NED [m] of (lat, lon, alt above ellipsoid) relative to home (lat, lon, alt)."""
    p = _geodetic_to_ecef(lat_deg, lon_deg, alt_m)
    h = _geodetic_to_ecef(*home)
    d = (p[0] - h[0], p[1] - h[1], p[2] - h[2])
    m = _ecef_to_ned_matrix(home[0], home[1])
    return tuple(m[i][0] * d[0] + m[i][1] * d[1] + m[i][2] * d[2] for i in range(3))  # type: ignore[return-value]


@functools.lru_cache(maxsize=64)  # telemetry converts around the same home ~100 times a second
def _home_frame(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[Vec3, Mat3]:
    return _geodetic_to_ecef(lat_deg, lon_deg, alt_m), _ecef_to_ned_matrix(lat_deg, lon_deg)


def ned_to_geodetic(ned_m: Vec3, home: Vec3) -> Vec3:
    """(lat_deg, lon_deg, alt_m) of a local NED point around home (lat, lon, alt)."""
    h, (m0, m1, m2) = _home_frame(home[0], home[1], home[2])
    n, e, d = ned_m
    # ECEF = home + Mᵀ ned (M is orthonormal); unrolled: telemetry converts ~55 times a second
    return _ecef_to_geodetic((h[0] + (m0[0] * n + m1[0] * e + m2[0] * d), h[1] + (m0[1] * n + m1[1] * e + m2[1] * d),
                              h[2] + (m0[2] * n + m1[2] * e + m2[2] * d)))


# ---------------------------------------------------------------- vectorised (logs)


def euler_from_quat_array(q_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions -> (..., 3) (roll, pitch, yaw) rad."""
    q = np.asarray(q_wxyz, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_from_euler_array(euler_rad: np.ndarray) -> np.ndarray:
    """(..., 3) (roll, pitch, yaw) -> (..., 4) quaternions (w, x, y, z)."""
    e = np.asarray(euler_rad, dtype=float)
    cr, sr = np.cos(0.5 * e[..., 0]), np.sin(0.5 * e[..., 0])
    cp, sp = np.cos(0.5 * e[..., 1]), np.sin(0.5 * e[..., 1])
    cy, sy = np.cos(0.5 * e[..., 2]), np.sin(0.5 * e[..., 2])
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def rot_from_euler_array(euler_rad: np.ndarray) -> np.ndarray:
    """(..., 3) Euler -> (..., 3, 3) R(Θ), body -> world."""
    e = np.asarray(euler_rad, dtype=float)
    cf, sf = np.cos(e[..., 0]), np.sin(e[..., 0])
    ct, st = np.cos(e[..., 1]), np.sin(e[..., 1])
    cp, sp = np.cos(e[..., 2]), np.sin(e[..., 2])
    rows = [
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def euler_from_rot_array(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 3) Euler, thesis eq. 37."""
    r = np.asarray(r, dtype=float)
    r32, r33, r31 = r[..., 2, 1], r[..., 2, 2], r[..., 2, 0]
    return np.stack(
        [np.arctan2(r32, r33), np.arctan2(-r31, np.hypot(r32, r33)), np.arctan2(r[..., 1, 0], r[..., 0, 0])],
        axis=-1,
    )


def flip_yz_array(v: np.ndarray) -> np.ndarray:
    """NED <-> NWU and FRD <-> FLU on (..., 3) arrays: (x, -y, -z)."""
    v = np.array(v, dtype=float, copy=True)
    v[..., 1:3] *= -1.0
    return v


def enu_to_ned_array(v: np.ndarray) -> np.ndarray:
    """ENU <-> NED on (..., 3) arrays (its own inverse)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def wrap_pi_array(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


# ---------------------------------------------------------------- source conventions -> NED/FRD
# Readers name a source's axes with these strings; the functions below are the only place
# they turn into sign flips and permutations. World: "ned", "nwu", "enu"; body: "frd", "flu".

WORLD_FRAMES = ("ned", "nwu", "enu")
BODY_FRAMES = ("frd", "flu")


def quat_mul_array(q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Hamilton product on (..., 4) arrays (broadcasting)."""
    q, r = np.asarray(q, dtype=float), np.asarray(r, dtype=float)
    w1, x1, y1, z1 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    w2, x2, y2, z2 = r[..., 0], r[..., 1], r[..., 2], r[..., 3]
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def _check_frames(world: str | None, body: str | None) -> None:
    if world is not None and world not in WORLD_FRAMES:
        raise ValueError(f"unknown world frame {world!r}; known: {', '.join(WORLD_FRAMES)}")
    if body is not None and body not in BODY_FRAMES:
        raise ValueError(f"unknown body frame {body!r}; known: {', '.join(BODY_FRAMES)}")


def world_vec_to_ned_array(v: np.ndarray, world: str) -> np.ndarray:
    """(..., 3) world-frame vectors (position, velocity, acceleration) -> NED."""
    _check_frames(world, None)
    if world == "nwu":
        return flip_yz_array(v)
    if world == "enu":
        return enu_to_ned_array(v)
    return np.array(v, dtype=float, copy=True)


def body_vec_to_frd_array(v: np.ndarray, body: str) -> np.ndarray:
    """(..., 3) body-frame vectors (rates, specific force) -> FRD."""
    _check_frames(None, body)
    return flip_yz_array(v) if body == "flu" else np.array(v, dtype=float, copy=True)


def world_up_sign(world: str) -> float:
    """-1 for z-up worlds: a rate about world z (Euler yaw rate) changes sign in NED."""
    _check_frames(world, None)
    return 1.0 if world == "ned" else -1.0


_Q_WORLD_TO_NED = {"ned": QUAT_IDENTITY, "nwu": _Q_NWU_TO_NED, "enu": _Q_ENU_TO_NED}
_Q_BODY_TO_FRD = {"frd": QUAT_IDENTITY, "flu": _Q_FLU_TO_FRD}


def quat_to_ned_frd_array(q_wxyz: np.ndarray, world: str, body: str) -> np.ndarray:
    """(..., 4) attitude quaternions of a `body` body in a `world` world -> FRD in NED."""
    _check_frames(world, body)
    a = np.asarray(_Q_WORLD_TO_NED[world])
    b = np.asarray(quat_conj(_Q_BODY_TO_FRD[body]))
    return quat_mul_array(quat_mul_array(a, q_wxyz), b)


def euler_to_ned_frd_array(euler_rad: np.ndarray, world: str, body: str) -> np.ndarray:
    """(..., 3) ZYX Euler angles measured in (world, body) -> ZYX Euler of FRD in NED.

    Roll and pitch of the result do not depend on the source yaw (every supported world has
    a vertical z axis), so attitude references without a yaw can pass yaw = 0.
    """
    q = quat_to_ned_frd_array(quat_from_euler_array(euler_rad), world, body)
    return euler_from_quat_array(q)


def euler_rates_from_body_rates_array(euler_rad: np.ndarray, omega_rad_s: np.ndarray) -> np.ndarray:
    """(..., 3) Euler angles and body rates -> (..., 3) Θ̇ = T(Θ) ω_B (thesis eq. 3)."""
    e, w = np.asarray(euler_rad, dtype=float), np.asarray(omega_rad_s, dtype=float)
    sf, cf = np.sin(e[..., 0]), np.cos(e[..., 0])
    ct, tt = np.cos(e[..., 1]), np.tan(e[..., 1])
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    return np.stack([p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct], axis=-1)


def accel_ned_from_specific_force_array(euler_rad: np.ndarray, f_frd_m_s2: np.ndarray,
                                        g_m_s2: float = 9.80665) -> np.ndarray:
    """Kinematic acceleration in NED from an accelerometer: a = R(Θ) f + (0, 0, g).

    The accelerometer measures specific force f = Rᵀ (a − g_ned) in FRD, ≈ (0, 0, −g) at rest.
    """
    a = np.einsum("...ij,...j->...i", rot_from_euler_array(euler_rad), np.asarray(f_frd_m_s2, dtype=float))
    a[..., 2] += g_m_s2
    return a


def geodetic_to_ned_array(lat_deg: np.ndarray, lon_deg: np.ndarray, alt_m: np.ndarray, home: Vec3) -> np.ndarray:
    """Vectorised geodetic_to_ned: (n,) lat, lon [deg], alt [m] -> (n, 3) NED [m] about home."""
    lat, lon = np.radians(np.asarray(lat_deg, float)), np.radians(np.asarray(lon_deg, float))
    alt = np.asarray(alt_m, float)
    sl = np.sin(lat)
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    ecef = np.stack([(n + alt) * np.cos(lat) * np.cos(lon), (n + alt) * np.cos(lat) * np.sin(lon),
                     (n * (1.0 - WGS84_E2) + alt) * sl], axis=-1)
    d = ecef - np.asarray(_geodetic_to_ecef(*home))
    return d @ np.asarray(_ecef_to_ned_matrix(home[0], home[1])).T
