"""The hybrid identified vehicle: seam, kinematics, ground contact, rates, YAML round trip."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from ground.identify import fit_gp
from models import frames
from models.hybrid import HybridConfig, HybridVehicle, Subsystem, make_runner
from models.loader import load_model
from models.process import Fopdt, StaticGain
from models.schema import SchemaError, dump_document
from models.vehicle import GRAVITY_M_S2, PilotCommand, VehicleModel, VehicleState

ATT = Fopdt(k=1.0, tp_s=0.09, td_s=0.065)
YAW = Fopdt(k=1.05, tp_s=0.1, td_s=0.026)
THR = StaticGain(k=20.0, bias=0.0)  # N per unit thrust_norm
MASS = 1.0
AIR = VehicleState(pos_ned_m=(0.0, 0.0, -10.0), on_ground=False)


def pm_vehicle(**kw) -> HybridVehicle:
    return HybridVehicle(HybridConfig(Subsystem("pm", ATT), Subsystem("pm", ATT), Subsystem("pm", YAW),
                                      Subsystem("pm", THR), mass_kg=MASS, **kw))


@pytest.fixture(scope="module")
def small_gp():
    """A GP-NARX of a known FOPDT at 25 Hz, small enough to fit in a second."""
    rng = np.random.default_rng(0)
    dt = 0.01
    u = np.repeat(rng.uniform(-0.2, 0.2, 40), 50)
    y = ATT.simulate(u, dt, 0.0)
    return fit_gp([(u, y)], dt, lags=2, delay_s=ATT.td_s, decimate=4, n_max=150, hyper_subset=None, restarts=1, rng=rng)


def test_implements_the_seam_and_hover_trim():
    v = pm_vehicle()
    assert isinstance(v, VehicleModel)
    assert v.hover_thrust_norm == pytest.approx(MASS * GRAVITY_M_S2 / 20.0)
    s = v.reset(AIR)
    for _ in range(800):  # 2 s at 400 Hz
        s = v.step(PilotCommand(0.0, 0.0, 0.0, v.hover_thrust_norm), 0.0025)
    assert s.pos_ned_m[2] == pytest.approx(-10.0, abs=1e-9)
    assert s.specific_force_frd_m_s2 == pytest.approx((0.0, 0.0, -GRAVITY_M_S2), abs=1e-9)
    assert s.thrust_n == pytest.approx(MASS * GRAVITY_M_S2)
    assert not s.on_ground


def test_kinematics_match_design_equations():
    v = pm_vehicle()
    v.reset(AIR)
    cmd = PilotCommand(0.1, -0.05, 0.0, 0.6)
    for _ in range(1200):
        s = v.step(cmd, 0.0025)
    roll, pitch, yaw = s.euler_rad
    assert roll == pytest.approx(0.1, abs=1e-6) and pitch == pytest.approx(-0.05, abs=1e-6)
    a_t = 0.6 * 20.0 / MASS
    # DESIGN §3 in NED: a = R(φ,θ,ψ) (0, 0, -T/m) + g e_z
    r = frames.rot_from_euler(roll, pitch, yaw)
    expect = (-a_t * r[0][2], -a_t * r[1][2], -a_t * r[2][2] + GRAVITY_M_S2)
    assert s.acc_ned_m_s2 == pytest.approx(expect, abs=1e-9)
    assert s.specific_force_frd_m_s2 == pytest.approx((0.0, 0.0, -a_t), abs=1e-9)
    assert frames.quat_rotate(s.q_wxyz, (1.0, 0.0, 0.0)) == pytest.approx(frames.quat_rotate(
        frames.quat_from_euler(roll, pitch, yaw), (1.0, 0.0, 0.0)))


def test_yaw_rate_integrates_and_body_rates_follow_euler_rates():
    v = pm_vehicle()
    v.reset(AIR)
    for _ in range(4000):  # 10 s of 0.5 rad/s
        s = v.step(PilotCommand(0.0, 0.0, 0.5, v.hover_thrust_norm), 0.0025)
    assert s.euler_rates_rad_s[2] == pytest.approx(0.5 * 1.05, abs=1e-6)
    s = v.step(PilotCommand(0.2, 0.0, 0.5, v.hover_thrust_norm), 0.0025)
    for _ in range(30):
        s = v.step(PilotCommand(0.2, 0.0, 0.5, v.hover_thrust_norm), 0.0025)
    euler = s.euler_rad
    rates = frames.euler_rates_from_body_rates(euler, s.omega_frd_rad_s)
    assert rates[0] > 0.1  # rolling towards 0.2 rad
    assert rates[2] == pytest.approx(0.525, abs=0.03)


def test_ground_contact_rest_no_sinking_takeoff_and_landing():
    v = pm_vehicle()
    s = v.reset()
    assert s.on_ground and s.pos_ned_m == (0.0, 0.0, 0.0)
    for _ in range(400):
        s = v.step(PilotCommand(0.3, 0.3, 1.0, 0.3), 0.0025)  # below weight: stays put, level
    assert s.on_ground and s.pos_ned_m[2] == 0.0 and s.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert s.euler_rad[0] == 0.0 and s.euler_rad[1] == 0.0
    for _ in range(400):
        s = v.step(PilotCommand(0.0, 0.0, 0.0, 0.7), 0.0025)
    assert not s.on_ground and s.pos_ned_m[2] < -0.5
    for _ in range(4000):
        s = v.step(PilotCommand(0.0, 0.0, 0.0, 0.4), 0.0025)
        assert s.pos_ned_m[2] <= 0.0
    assert s.on_ground and s.vel_ned_m_s == (0.0, 0.0, 0.0)


def test_pm_is_exact_at_any_rate():
    """400 Hz and 100 Hz give the same attitude at the common instants (exact discretisation)."""
    rng = np.random.default_rng(1)
    refs = rng.uniform(-0.2, 0.2, 100)
    a, b = pm_vehicle(), pm_vehicle()
    a.reset(AIR)
    b.reset(AIR)
    for r in refs:
        cmd = PilotCommand(float(r), 0.0, 0.0, a.hover_thrust_norm)
        sa = a.step(cmd, 0.01)
        for _ in range(4):
            sb = b.step(cmd, 0.0025)
        assert sa.euler_rad[0] == pytest.approx(sb.euler_rad[0], abs=1e-12)


def test_narx_runner_interpolates_between_its_samples(small_gp):
    sub = Subsystem("gp", None, small_gp.model, small_gp.dt_s)
    assert small_gp.dt_s == pytest.approx(0.04)
    slow, fast = make_runner(sub), make_runner(sub)
    slow.reset(0.0, 0.0)
    fast.reset(0.0, 0.0)
    rng = np.random.default_rng(2)
    y_prev = 0.0
    for u in rng.uniform(-0.2, 0.2, 30):
        ys = slow.step(float(u), 0.04)
        yf = [fast.step(float(u), 0.01) for _ in range(4)]
        assert yf[-1] == pytest.approx(ys, abs=1e-12)
        # in between: on the straight line from the previous sample to the next
        for j, y in enumerate(yf[:-1]):
            assert y == pytest.approx(y_prev + (ys - y_prev) * (j + 1) / 4, abs=1e-12)
        y_prev = ys
    # the GP reproduces the FOPDT it learned, free running
    u = np.repeat(rng.uniform(-0.15, 0.15, 10), 100)
    run = make_runner(sub)
    run.reset(0.0, 0.0)
    y = np.array([0.0] + [run.step(float(x), 0.01) for x in u[:-1]])
    assert np.sqrt(np.mean((y - ATT.simulate(u, 0.01, 0.0)) ** 2)) < 0.01


def _gp_vehicle(small_gp) -> HybridVehicle:
    g = Subsystem("gp", ATT, small_gp.model, small_gp.dt_s)
    return HybridVehicle(HybridConfig(g, Subsystem("pm", ATT, small_gp.model, small_gp.dt_s), Subsystem("pm", YAW),
                                      Subsystem("pm", THR), mass_kg=MASS, notes="test"))


def test_yaml_round_trip_is_bit_identical(small_gp, tmp_path):
    v = _gp_vehicle(small_gp)
    path = tmp_path / "m.yaml"
    dump_document(v.to_dict(), path)
    w = load_model(path)
    assert isinstance(w, HybridVehicle)
    assert w.to_dict() == v.to_dict()
    assert w.hover_thrust_norm == v.hover_thrust_norm
    rng = np.random.default_rng(3)
    v.reset(AIR)
    w.reset(AIR)
    for r in rng.uniform(-0.2, 0.2, 400):
        cmd = PilotCommand(float(r), float(-r), 0.3, 0.5)
        assert v.step(cmd, 0.0025) == w.step(cmd, 0.0025)


def test_bad_files_name_the_key(small_gp, tmp_path):
    good = _gp_vehicle(small_gp).to_dict()

    def load_with(mutate) -> str:
        doc = yaml.safe_load(yaml.safe_dump(good))
        mutate(doc)
        p = tmp_path / "bad.yaml"
        dump_document(doc, p)
        with pytest.raises(SchemaError) as e:
            load_model(p)
        return str(e.value)

    assert "subsystems.roll.use" in load_with(lambda d: d["subsystems"]["roll"].update(use="nn"))
    assert "subsystems.pitch.pm.tp_s" in load_with(lambda d: d["subsystems"]["pitch"]["pm"].update(tp_s=-1.0))
    assert "subsystems.thrust" in load_with(lambda d: d["subsystems"].pop("thrust"))
    assert "mass_kg" in load_with(lambda d: d.update(mass_kg="heavy"))
    assert "subsystems.yaw_rate.pm.colour" in load_with(lambda d: d["subsystems"]["yaw_rate"]["pm"].update(colour=1))
    assert "subsystems.roll.gp.narx" in load_with(lambda d: d["subsystems"]["roll"]["gp"]["narx"].update(lags=3))
    assert "subsystems.yaw_rate.use" in load_with(lambda d: d["subsystems"]["yaw_rate"].update(use="gp"))


def test_bundled_default_model_loads_and_flies():
    from models.loader import DATA_DIR

    path = DATA_DIR / "hybrid_default.yaml"
    if not path.exists():
        pytest.skip("hybrid_default.yaml not generated yet")
    v = load_model(path)
    assert isinstance(v, HybridVehicle)
    assert 0.2 < v.hover_thrust_norm < 0.8
    s = v.reset(AIR)
    for _ in range(2000):
        s = v.step(PilotCommand(0.0, 0.0, 0.0, v.hover_thrust_norm), 0.0025)
    assert abs(s.vel_ned_m_s[2]) < 0.5 and all(math.isfinite(x) for x in s.pos_ned_m)
