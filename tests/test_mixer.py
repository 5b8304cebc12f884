"""Rotor mixing (eq. 9 in FRD) and its inverse with saturation priorities."""

import math

import pytest

from models.mixer import allocate, mix
from models.quad_params import QuadParams

P = QuadParams()


def sq(w):
    return tuple(x * x for x in w)


def test_mix_signs_frd():
    h = 600.0
    base = mix(sq((h,) * 4), P)
    assert base[1:] == (0.0, 0.0, 0.0)
    assert mix(sq((h, h, h, h + 50)), P)[1] > 0  # left rotor faster -> right side down (+roll)
    assert mix(sq((h + 50, h, h, h)), P)[2] > 0  # front faster -> nose up (+pitch)
    assert mix(sq((h + 50, h, h + 50, h)), P)[3] > 0  # CCW rotors faster -> nose right (+yaw)
    t, l, m, n = mix((1.0, 2.0, 3.0, 4.0), P)
    b, bl, d = P.thrust_coeff_n_s2, P.thrust_coeff_n_s2 * P.arm_length_m, P.drag_coeff_n_m_s2
    assert (t, l, m, n) == pytest.approx((10 * b, 2 * bl, -2 * bl, -2 * d))


@pytest.mark.parametrize("wrench", [(9.8, 0.1, -0.05, 0.01), (15.0, -0.3, 0.2, -0.05), (5.0, 0.0, 0.0, 0.0)])
def test_allocate_round_trip(wrench):
    w = allocate(*wrench, P)
    assert mix(sq(w), P) == pytest.approx(wrench, rel=1e-9, abs=1e-12)


def test_yaw_given_up_first_thrust_kept():
    t = 12.0
    w = allocate(t, 0.05, 0.0, 5.0, P)  # yaw demand far beyond authority
    got = mix(sq(w), P)
    assert got[0] == pytest.approx(t, rel=1e-12)  # thrust kept
    assert got[1] == pytest.approx(0.05, rel=1e-9)  # roll kept
    assert 0.0 < got[3] < 5.0  # yaw reduced, same sign
    assert all(P.rotor_speed_min_rad_s <= x <= P.rotor_speed_max_rad_s for x in w)
    assert max(w) == pytest.approx(P.rotor_speed_max_rad_s) or min(w) == pytest.approx(P.rotor_speed_min_rad_s)


def test_roll_pitch_priority_at_full_throttle():
    w = allocate(P.thrust_max_n, 0.2, 0.0, 0.0, P)
    t, l, m, n = mix(sq(w), P)
    assert l == pytest.approx(0.2, rel=1e-9)  # attitude kept, thrust shaved
    assert t < P.thrust_max_n


def test_allocate_limits_and_zero():
    assert allocate(0.0, 0.0, 0.0, 0.0, P) == (0.0, 0.0, 0.0, 0.0)
    w = allocate(1e6, 1e3, -1e3, 1e3, P)
    assert all(0.0 <= x <= 1000.0 and math.isfinite(x) for x in w)
