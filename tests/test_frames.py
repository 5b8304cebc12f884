"""Every frame function against hand-computed vectors, and round trips both ways."""

import math

import numpy as np
import pytest

from models import frames as F

D = math.radians
S = math.sqrt(0.5)


def close(a, b, tol=1e-12):
    np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), atol=tol, rtol=0)


def same_rotation(q1, q2, tol=1e-12):
    assert abs(abs(sum(a * b for a, b in zip(q1, q2))) - 1.0) < tol


# ---- quaternions -------------------------------------------------------------

def test_quat_from_euler_known():
    close(F.quat_from_euler(0, 0, D(90)), (S, 0, 0, S))  # yaw 90° about z (down)
    close(F.quat_from_euler(D(90), 0, 0), (S, S, 0, 0))
    close(F.quat_from_euler(0, D(90), 0), (S, 0, S, 0))


def test_quat_rotate_known_vectors():
    # yaw 90° (nose east): body forward points east in NED
    q = F.quat_from_euler(0, 0, D(90))
    close(F.quat_rotate(q, (1, 0, 0)), (0, 1, 0))
    close(F.quat_rotate_inv(q, (0, 1, 0)), (1, 0, 0))
    # pitch +90° (nose up): body forward points up = -z NED
    q = F.quat_from_euler(0, D(90), 0)
    close(F.quat_rotate(q, (1, 0, 0)), (0, 0, -1))
    # roll +90° (right wing down): body right points down
    q = F.quat_from_euler(D(90), 0, 0)
    close(F.quat_rotate(q, (0, 1, 0)), (0, 0, 1))


def test_quat_mul_conj_normalize():
    q = F.quat_normalize((1.0, 2.0, -3.0, 0.5))
    close(F.quat_mul(q, F.quat_conj(q)), (1, 0, 0, 0))
    close(F.quat_mul(F.QUAT_IDENTITY, q), q)
    # composition: yaw 90 then yaw 90 = yaw 180
    qy = F.quat_from_euler(0, 0, D(90))
    same_rotation(F.quat_mul(qy, qy), F.quat_from_euler(0, 0, D(180)))
    with pytest.raises(ValueError):
        F.quat_normalize((0.0, 0.0, 0.0, 0.0))


def test_axis_angle():
    close(F.quat_from_axis_angle((0, 0, 2.0), D(90)), (S, 0, 0, S))
    close(F.quat_from_axis_angle((0, 0, 0), 1.0), (1, 0, 0, 0))


@pytest.mark.parametrize("e", [(0.1, -0.2, 0.3), (D(-170), D(80), D(179)), (D(45), D(-45), D(-90))])
def test_euler_quat_rot_round_trips(e):
    q = F.quat_from_euler(*e)
    close(F.euler_from_quat(q), e)
    r = F.rot_from_euler(*e)
    close(F.rot_from_quat(q), r)
    close(F.euler_from_rot(r), e)
    same_rotation(F.quat_from_rot(r), q)
    # R rotates like q
    v = (0.3, -1.2, 2.5)
    close([sum(r[i][j] * v[j] for j in range(3)) for i in range(3)], F.quat_rotate(q, v))


def test_rot_from_euler_thesis_matrix_known():
    # yaw 90°: R = [[0,-1,0],[1,0,0],[0,0,1]]
    close(F.rot_from_euler(0, 0, D(90)), ((0, -1, 0), (1, 0, 0), (0, 0, 1)))
    # roll 90°: R = [[1,0,0],[0,0,-1],[0,1,0]]
    close(F.rot_from_euler(D(90), 0, 0), ((1, 0, 0), (0, 0, -1), (0, 1, 0)))


def test_quat_from_rot_all_branches():
    for e in [(0, 0, 0), (D(179), 0, 0), (0, D(89), D(179)), (0, 0, D(179)), (D(120), D(-30), D(60))]:
        q = F.quat_from_euler(*e)
        same_rotation(F.quat_from_rot(F.rot_from_quat(q)), q)


def test_euler_rates_known_and_round_trip():
    # level: Euler rates equal body rates
    close(F.euler_rates_from_body_rates((0, 0, 0.7), (0.1, 0.2, 0.3)), (0.1, 0.2, 0.3))
    # roll 90°: body q (pitch rate) maps to -yaw... hand: θ̇ = cφ q - sφ r = -r; ψ̇ = (sφ q + cφ r)/cθ = q
    close(F.euler_rates_from_body_rates((D(90), 0, 0), (0.0, 0.2, 0.3)), (0.0, -0.3, 0.2))
    e, w = (0.3, -0.4, 1.0), (0.5, -0.2, 0.9)
    close(F.body_rates_from_euler_rates(e, F.euler_rates_from_body_rates(e, w)), w)


def test_wrap_pi():
    assert F.wrap_pi(math.pi + 0.1) == pytest.approx(-math.pi + 0.1)
    assert F.wrap_pi(-0.5) == pytest.approx(-0.5)
    close(F.wrap_pi_array([3 * math.pi, 0.2]), [-math.pi, 0.2])


# ---- axis conventions -----------------------------------------------------------

def test_axis_conventions_known_and_inverse():
    close(F.ned_to_nwu((1, 2, 3)), (1, -2, -3))
    close(F.nwu_to_ned((1, -2, -3)), (1, 2, 3))
    close(F.frd_to_flu((1, 2, 3)), (1, -2, -3))
    close(F.flu_to_frd((1, -2, -3)), (1, 2, 3))
    close(F.enu_to_ned((1, 2, 3)), (2, 1, -3))  # east 1, north 2, up 3
    close(F.ned_to_enu((2, 1, -3)), (1, 2, 3))
    close(F.flip_yz_array([[1, 2, 3]]), [[1, -2, -3]])
    close(F.enu_to_ned_array([[1, 2, 3]]), [[2, 1, -3]])


def test_attitude_convention_changes():
    # An FLU body yawed 90° left (CCW from above) in an NWU world is, in NED/FRD, yaw -90°.
    q_nwu = F.quat_from_euler(0, 0, D(90))
    same_rotation(F.quat_nwu_flu_to_ned_frd(q_nwu), F.quat_from_euler(0, 0, D(-90)))
    close(F.euler_nwu_flu_to_ned_frd((0.1, 0.2, 0.3)), (0.1, -0.2, -0.3))
    close(F.euler_ned_frd_to_nwu_flu((0.1, -0.2, -0.3)), (0.1, 0.2, 0.3))
    # ENU: an FLU body with yaw 0 faces east: in NED its yaw is +90°.
    same_rotation(F.quat_enu_flu_to_ned_frd(F.QUAT_IDENTITY), F.quat_from_euler(0, 0, D(90)))
    # ENU yaw +90° (facing north) -> NED yaw 0; pitch up in ENU/FLU (negative about y-left) stays pitch up
    same_rotation(F.quat_enu_flu_to_ned_frd(F.quat_from_euler(0, 0, D(90))), F.QUAT_IDENTITY)
    same_rotation(F.quat_enu_flu_to_ned_frd(F.quat_from_euler(0, D(-20), D(90))), F.quat_from_euler(0, D(20), 0))
    # vectors agree: rotating an FLU body vector with the ENU attitude, then converting, equals NED path
    q = F.quat_normalize((0.9, 0.1, -0.3, 0.2))
    v_flu = (0.3, 0.5, -0.7)
    lhs = F.enu_to_ned(F.quat_rotate(q, v_flu))
    rhs = F.quat_rotate(F.quat_enu_flu_to_ned_frd(q), F.flu_to_frd(v_flu))
    close(lhs, rhs)
    lhs = F.nwu_to_ned(F.quat_rotate(q, v_flu))
    close(lhs, F.quat_rotate(F.quat_nwu_flu_to_ned_frd(q), F.flu_to_frd(v_flu)))
    # and back
    same_rotation(F.quat_ned_frd_to_enu_flu(F.quat_enu_flu_to_ned_frd(q)), q)
    same_rotation(F.quat_ned_frd_to_nwu_flu(F.quat_nwu_flu_to_ned_frd(q)), q)


# ---- geodetic -----------------------------------------------------------------

HOME = (47.397742, 8.545594, 488.0)  # PX4 SITL default home (Zurich)


def test_geodetic_known_offsets():
    # 1 arc-second of latitude at 47.4° is ~30.87 m; at the equator 1e-5 deg lon ≈ 1.11319 m
    n, e, d = F.geodetic_to_ned(HOME[0] + 1 / 3600, HOME[1], HOME[2], HOME)
    assert n == pytest.approx(30.87, abs=0.02) and abs(e) < 1e-6 and abs(d) < 1e-3
    n, e, d = F.geodetic_to_ned(0.0, 1e-5, 0.0, (0.0, 0.0, 0.0))
    assert e == pytest.approx(1.11319, abs=1e-4) and abs(n) < 1e-9
    n, e, d = F.geodetic_to_ned(*HOME[:2], HOME[2] + 10.0, HOME)
    assert d == pytest.approx(-10.0, abs=1e-9)


@pytest.mark.parametrize("ned", [(0, 0, 0), (100.0, -250.0, -30.0), (-1234.5, 987.6, 12.0)])
def test_geodetic_round_trip(ned):
    lat, lon, alt = F.ned_to_geodetic(ned, HOME)
    close(F.geodetic_to_ned(lat, lon, alt, HOME), ned, tol=1e-6)
    back = F.ned_to_geodetic(F.geodetic_to_ned(lat, lon, alt, HOME), HOME)
    close(back[:2], (lat, lon), tol=1e-10)


# ---- vectorised versions equal the scalar ones --------------------------------------

def test_arrays_match_scalars():
    rng = np.random.default_rng(0)
    e = rng.uniform([-3, -1.5, -3], [3, 1.5, 3], size=(20, 3))
    q = F.quat_from_euler_array(e)
    for i in range(20):
        close(q[i], F.quat_from_euler(*e[i]))
        close(F.rot_from_euler_array(e)[i], F.rot_from_euler(*e[i]))
    close(F.euler_from_quat_array(q), e, tol=1e-9)
    close(F.euler_from_rot_array(F.rot_from_euler_array(e)), e, tol=1e-9)
