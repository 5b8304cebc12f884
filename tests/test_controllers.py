"""Modified PID, stability controller step responses, position controller moves."""

import math

import pytest

from models.physics_vehicle import PhysicsVehicle
from models.pid import Pid, PidGains
from models.position import PositionController, PositionTarget
from models.vehicle import PilotCommand, VehicleModel, VehicleState

DT = 0.0025  # 400 Hz, the emulator's default rate


def airborne(z=-10.0):
    v = PhysicsVehicle()
    v.reset(VehicleState(pos_ned_m=(0.0, 0.0, z), on_ground=False))
    return v


# ---- PID --------------------------------------------------------------------------

def test_pid_derivative_on_measurement_no_kick():
    pid = Pid(PidGains(kp=2.0, kd=5.0))
    assert pid.update(0.0, 0.0, 0.01) == 0.0
    # a reference step with a still measurement: only the proportional term acts
    assert pid.update(1.0, 0.0, 0.01) == pytest.approx(2.0)
    # a moving measurement is damped: -Kd dy/dt
    assert pid.update(1.0, 0.1, 0.01) == pytest.approx(2.0 * 0.9 - 5.0 * 10.0)
    assert pid.update(1.0, 0.1, 0.01, dy_dt=0.0) == pytest.approx(1.8)


def test_pid_integral_limits_and_antiwindup():
    pid = Pid(PidGains(kp=0.0, ki=10.0, i_limit=0.5, out_limit=1.0))
    for _ in range(1000):
        u = pid.update(1.0, 0.0, 0.01)
    assert u == pytest.approx(0.5) and pid.integral == pytest.approx(0.5)
    pid = Pid(PidGains(kp=5.0, ki=10.0, out_limit=1.0))
    for _ in range(1000):
        assert pid.update(1.0, 0.0, 0.01) <= 1.0
    assert pid.integral < 0.2  # frozen while saturated: no wind-up
    pid = Pid(PidGains(kp=0.0, ki=1.0, i_zone=0.5))
    pid.update(1.0, 0.0, 1.0)
    assert pid.integral == 0.0
    pid.update(0.2, 0.0, 1.0)
    assert pid.integral == pytest.approx(0.2)


def test_pid_gains_validation():
    with pytest.raises(ValueError, match="kp"):
        PidGains(kp=-1.0)


# ---- stability controller ---------------------------------------------------------

def step_response(axis, ref, seconds=2.0):
    v = airborne()
    ys = []
    for _ in range(int(seconds / DT)):
        c = [0.0, 0.0, 0.0, v.hover_thrust_norm]
        c[axis] = ref
        s = v.step(PilotCommand(*c), DT)
        ys.append(s.euler_rates_rad_s[2] if axis == 2 else s.euler_rad[axis])
    return ys


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_attitude_step_10deg(axis, sign):
    ref = sign * math.radians(10.0)
    ys = [y / ref for y in step_response(axis, ref)]
    t90 = next(i for i, y in enumerate(ys) if y >= 0.9) * DT
    assert t90 <= 0.5
    assert max(ys) < 1.10
    assert abs(ys[-1] - 1.0) < 0.03


def test_yaw_rate_step_60deg_s_settles_in_half_second():
    ref = math.radians(60.0)
    ys = [y / ref for y in step_response(2, ref)]
    settled = max(i for i, y in enumerate(ys) if abs(y - 1.0) > 0.05) * DT  # ±5 % band
    assert settled <= 0.5
    assert max(ys) < 1.10


def test_signs_positive_refs_move_positive_ned():
    """+roll banks right and drifts east; +pitch noses up and drifts south (at yaw 0)."""
    for axis, drift_idx, drift_sign in ((0, 1, +1), (1, 0, -1)):
        v = airborne()
        c = [0.0, 0.0, 0.0, v.hover_thrust_norm]
        c[axis] = math.radians(10)
        for _ in range(int(1.0 / DT)):
            s = v.step(PilotCommand(*c), DT)
        assert s.euler_rad[axis] > 0.15
        assert drift_sign * s.vel_ned_m_s[drift_idx] > 0.5


# ---- position controller ----------------------------------------------------------

def fly_to(v, target, seconds):
    pc = PositionController()
    errs = []
    for _ in range(int(seconds / DT)):
        cmd = pc.update(v.state, PositionTarget(pos_ned_m=target, yaw_rad=0.0), v.hover_thrust_norm, DT)
        s = v.step(cmd, DT)
        errs.append(math.dist(s.pos_ned_m, target))
    return errs


@pytest.mark.parametrize("target", [(5.0, 0.0, -10.0), (0.0, -5.0, -10.0), (3.0, 4.0, -10.0), (0.0, 0.0, -12.0)])
def test_position_move_settles_and_holds(target):
    v = airborne()
    errs = fly_to(v, target, 20.0)
    last_out = max(i for i, e in enumerate(errs) if e > 0.05) * DT
    assert last_out < 8.0  # settled within 5 cm ...
    assert 20.0 - last_out >= 10.0  # ... and held within 5 cm for at least 10 s


def test_take_off_from_ground_and_land():
    v = PhysicsVehicle()
    assert isinstance(v, VehicleModel)
    v.reset()
    for _ in range(int(2.0 / DT)):
        s = v.step(PilotCommand(0, 0, 0, 0.0), DT)
    assert s.on_ground and s.pos_ned_m == (0.0, 0.0, 0.0) and s.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert s.specific_force_frd_m_s2 == pytest.approx((0.0, 0.0, -9.80665))
    errs = fly_to(v, (0.0, 0.0, -3.0), 10.0)
    assert errs[-1] < 0.05 and not v.state.on_ground
    fly_to(v, (0.0, 0.0, 0.5), 10.0)  # descend into the ground: it stops there
    assert v.state.pos_ned_m[2] == 0.0 and v.state.on_ground


def test_nan_command_is_safe():
    v = airborne()
    s = v.step(PilotCommand(float("nan"), float("inf"), float("nan"), float("nan")), DT)
    assert all(math.isfinite(x) for x in (*s.pos_ned_m, *s.q_wxyz, *s.omega_frd_rad_s))
