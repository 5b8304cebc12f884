"""Truth plant: hover, free fall, torque-free spin, quaternion norm, purity, ground contact."""

import math

import numpy as np
import pytest

from models import frames, plant
from models.quad_params import QuadParams
from models.plant import PlantState

P = QuadParams()
W_HOVER = P.hover_rotor_speed_rad_s


def run(state, cmd, dt, n, p=P):
    for _ in range(n):
        state = plant.step(state, cmd, p, dt)
    return state


def test_hover_holds_altitude_1mm_10s():
    s0 = PlantState(pos_ned_m=(0, 0, -10.0), rotor_rad_s=(W_HOVER,) * 4)
    s = run(s0, (W_HOVER,) * 4, 0.001, 10_000)
    assert abs(s.pos_ned_m[2] + 10.0) < 1e-3
    assert math.dist(s.pos_ned_m, s0.pos_ned_m) < 1e-3
    assert plant.thrust_n(s, P) == pytest.approx(P.mass_kg * P.gravity_m_s2, rel=1e-12)


def test_free_fall_matches_half_g_t2():
    s = PlantState(pos_ned_m=(0, 0, -100.0))
    t = 2.0
    s = run(s, (0.0,) * 4, 0.001, 2000)
    assert s.pos_ned_m[2] == pytest.approx(-100.0 + 0.5 * P.gravity_m_s2 * t * t, abs=1e-6)
    assert s.vel_ned_m_s[2] == pytest.approx(P.gravity_m_s2 * t, abs=1e-9)


def test_torque_free_spin_conserves_angular_momentum():
    p = QuadParams(ixx_kg_m2=0.01, iyy_kg_m2=0.014, izz_kg_m2=0.022)  # asymmetric: real precession
    s = PlantState(pos_ned_m=(0, 0, -1e6), q_wxyz=frames.quat_from_euler(0.3, -0.2, 1.0),
                   omega_frd_rad_s=(2.0, -1.0, 3.0))

    def h_world(st):
        w = st.omega_frd_rad_s
        return np.array(frames.quat_rotate(st.q_wxyz, (p.ixx_kg_m2 * w[0], p.iyy_kg_m2 * w[1], p.izz_kg_m2 * w[2])))

    h0 = h_world(s)
    s = run(s, (0.0,) * 4, 0.0005, 4000, p)
    assert np.linalg.norm(h_world(s) - h0) / np.linalg.norm(h0) < 1e-9
    assert s.omega_frd_rad_s != (2.0, -1.0, 3.0)  # it did precess


def test_quaternion_norm_stays_one():
    s = PlantState(pos_ned_m=(0, 0, -1e5), omega_frd_rad_s=(5.0, -7.0, 11.0))
    for _ in range(3000):
        s = plant.step(s, (600, 700, 650, 720), P, 0.002)
        n = math.sqrt(sum(c * c for c in s.q_wxyz))
        assert abs(n - 1.0) < 1e-12


def test_step_is_pure_and_deterministic():
    s = PlantState(pos_ned_m=(1, 2, -3), vel_ned_m_s=(0.1, 0.2, 0.3), q_wxyz=frames.quat_from_euler(0.1, 0.2, 0.3),
                   omega_frd_rad_s=(0.3, 0.2, 0.1), rotor_rad_s=(600, 610, 620, 630))
    copy = PlantState(*s)
    a = plant.step(s, (700, 650, 600, 680), P, 0.001)
    b = plant.step(s, (700, 650, 600, 680), P, 0.001)
    assert a == b and s == copy


def test_motor_lag_first_order():
    p = QuadParams(motor_time_constant_s=0.05)
    s = PlantState(pos_ned_m=(0, 0, -1e4))
    s = run(s, (800.0,) * 4, 0.001, 50, p)  # one time constant
    assert s.rotor_rad_s[0] == pytest.approx(800.0 * (1 - math.exp(-1)), rel=1e-6)
    ideal = plant.step(PlantState(pos_ned_m=(0, 0, -10)), (500.0,) * 4, QuadParams(motor_time_constant_s=0.0), 0.001)
    assert ideal.rotor_rad_s == (500.0,) * 4


def test_rotor_command_clipped_nan_safe():
    s = plant.step(PlantState(pos_ned_m=(0, 0, -10)), (float("nan"), 1e9, -5, 500), P, 0.001)
    assert all(math.isfinite(v) for v in (*s.pos_ned_m, *s.rotor_rad_s))
    assert plant.clip_rotor_command((float("nan"), 1e9, -5, 500), P) == (0.0, 1000.0, 0.0, 500.0)


def test_landed_zero_thrust_stays_put():
    s = PlantState()
    s = run(s, (0.0,) * 4, 0.001, 3000)
    assert s.pos_ned_m == (0.0, 0.0, 0.0) and s.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert plant.resting_on_ground(s, P)
    assert plant.acceleration_ned(s, P) == (0.0, 0.0, 0.0)


def test_never_sinks_below_ground_and_takes_off():
    s = PlantState(pos_ned_m=(0, 0, -2.0))
    for _ in range(2000):  # fall from 2 m with motors off
        s = plant.step(s, (0.0,) * 4, P, 0.001)
        assert s.pos_ned_m[2] <= 0.0
    assert s.pos_ned_m[2] == 0.0 and s.vel_ned_m_s == (0.0, 0.0, 0.0)
    w = 1.1 * W_HOVER  # thrust 1.21 m g: lifts off
    s = run(s, (w,) * 4, 0.001, 1000)
    assert s.pos_ned_m[2] < -0.5 and s.vel_ned_m_s[2] < 0.0


def test_params_validation():
    with pytest.raises(ValueError, match="mass_kg"):
        QuadParams(mass_kg=-1.0)
    with pytest.raises(ValueError, match="ixx_kg_m2"):
        QuadParams(ixx_kg_m2=0.0)
    with pytest.raises(ValueError, match="rotor_speed_min"):
        QuadParams(rotor_speed_min_rad_s=2000.0)
    assert QuadParams().hover_thrust_norm == pytest.approx(9.80665 / 22.0)
