"""Effects library: each effect's physics, its use inside the truth plant, YAML round trips."""

import math

import pytest
import yaml

from models import effects as E
from models import frames
from models.augmented import AugmentedVehicle
from models.loader import load_model
from models.physics_vehicle import PhysicsVehicle
from models.position import PositionController, PositionTarget
from models.schema import SchemaError
from models.vehicle import GRAVITY_M_S2, PilotCommand, VehicleState

LEVEL = frames.QUAT_IDENTITY
DT = 0.0025


def ctx(pos=(0, 0, -5.0), vel=(0, 0, 0), q=LEVEL, a_t=GRAVITY_M_S2):
    return E.EffectContext(pos, vel, q, a_t)


def test_linear_drag_body_axes():
    d = E.LinearDrag(0.4, 0.5, 0.0)
    assert d.accel_ned(ctx(vel=(2.0, 0, 0))) == pytest.approx((-0.8, 0, 0))
    yawed = frames.quat_from_euler(0, 0, math.radians(90))  # body x points east
    assert d.accel_ned(ctx(vel=(2.0, 0, 0), q=yawed)) == pytest.approx((-1.0, 0, 0), abs=1e-12)


def test_quadratic_drag():
    assert E.QuadraticDrag(0.1).accel_ned(ctx(vel=(3.0, 4.0, 0))) == pytest.approx((-1.5, -2.0, 0))


def test_ground_effect_cheeseman_bennett():
    g = E.GroundEffect(rotor_radius_m=0.12)
    h = 0.3
    assert g.thrust_scale(ctx(pos=(0, 0, -h))) == pytest.approx(1 / (1 - (0.12 / (4 * h)) ** 2))
    assert g.thrust_scale(ctx(pos=(0, 0, -50))) == pytest.approx(1.0, abs=1e-5)
    assert g.thrust_scale(ctx(pos=(0, 0, 0))) == pytest.approx(4 / 3)  # held at h = R/2


def test_wind_and_attitude_bias():
    assert E.Wind(2.0, -1.0, 0.5).accel_ned(ctx()) == (1.0, -0.5, 0.0)
    b = E.AttitudeBias(roll_bias_rad=0.05)
    a = b.accel_ned(ctx())
    # thrust axis rolled right: thrust pushes east with g sin(0.05)
    assert a[1] == pytest.approx(GRAVITY_M_S2 * math.sin(0.05))
    assert a[2] == pytest.approx(GRAVITY_M_S2 * (1 - math.cos(0.05)))


def test_command_filters():
    lag = E.ThrustLag(0.1).make_filter()
    lag.apply(PilotCommand(thrust_norm=0.0), 0.01)
    y = [lag.apply(PilotCommand(thrust_norm=1.0), 0.01).thrust_norm for _ in range(10)]
    assert y[-1] == pytest.approx(1 - math.exp(-1.0))
    d = E.CommandDelay(0.05).make_filter()
    out = [d.apply(PilotCommand(roll_ref_rad=float(k)), 0.01).roll_ref_rad for k in range(10)]
    assert out == pytest.approx([0.0] * 6 + [1.0, 2.0, 3.0, 4.0])  # holds the first command
    half = E.CommandDelay(0.035).make_filter()  # between samples: interpolated, not quantised
    out = [half.apply(PilotCommand(roll_ref_rad=float(k)), 0.01).roll_ref_rad for k in range(10)]
    assert out[6:] == pytest.approx([2.5, 3.5, 4.5, 5.5])
    c = E.ThrustCurve(0.5).make_filter()
    assert c.apply(PilotCommand(thrust_norm=0.5), 0.01).thrust_norm == pytest.approx(0.375)
    s = E.BatterySag(0.01).make_filter()
    for _ in range(100):
        last = s.apply(PilotCommand(thrust_norm=0.5), 0.1)
    assert last.thrust_norm == pytest.approx(0.5 * (1 - 0.01 * 0.5 * 9.9))


def hover_then_fly(model, target, seconds=8.0):
    model.reset(VehicleState(pos_ned_m=(0, 0, -5.0), on_ground=False))
    pc = PositionController()
    for _ in range(int(seconds / DT)):
        s = model.step(pc.update(model.state, PositionTarget(pos_ned_m=target, yaw_rad=0.0),
                                 model.hover_thrust_norm, DT), DT)
    return s


def test_hidden_drag_in_physics_vehicle_changes_flight():
    plain = PhysicsVehicle()
    drag = plain.with_effects((E.LinearDrag(0.5, 0.5, 0.5),))  # isotropic: world-frame drag
    plain.reset(VehicleState(pos_ned_m=(0, 0, -20.0), on_ground=False))
    drag.reset(VehicleState(pos_ned_m=(0, 0, -20.0), on_ground=False))
    cmd = PilotCommand(0.0, math.radians(-10), 0.0, plain.hover_thrust_norm / math.cos(math.radians(10)))
    for _ in range(int(12 / DT)):
        a, b = plain.step(cmd, DT), drag.step(cmd, DT)
    # terminal speed with drag: g tan(10°)/0.5 ≈ 3.46 m/s; without it keeps accelerating
    assert b.vel_ned_m_s[0] == pytest.approx(GRAVITY_M_S2 * math.tan(math.radians(10)) / 0.5, rel=0.03)
    assert a.vel_ned_m_s[0] > 15.0
    # the accelerometer sees the drag (specific force includes it)
    assert b.specific_force_frd_m_s2[0] < -0.5


def test_wind_pushes_hover_and_controller_holds():
    v = PhysicsVehicle(effects=(E.Wind(3.0, 0.0, 0.5),))
    s = hover_then_fly(v, (0.0, 0.0, -5.0), 40.0)
    assert math.dist(s.pos_ned_m, (0, 0, -5.0)) < 0.1  # integrators lean into the wind
    assert s.euler_rad[1] > math.radians(3)  # nose up to push south against a northward push


def test_yaml_round_trip_with_effects(tmp_path):
    effs = (E.LinearDrag(0.4, 0.45, 0.1), E.GroundEffect(0.1), E.CommandDelay(0.03), E.ThrustCurve(0.3))
    v = PhysicsVehicle(effects=effs)
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(v.to_dict()))
    w = load_model(p)
    assert w.effects.effects == effs
    aug = tmp_path / "aug.yaml"
    aug.write_text(yaml.safe_dump(AugmentedVehicle.to_dict(PhysicsVehicle().to_dict(), effs,
                                                           evidence={"named": ["linear_drag"]})))
    a = load_model(aug)
    assert a.effects.effects == effs
    for m in (v, w, a):
        m.reset(VehicleState(pos_ned_m=(0, 0, -1.0), on_ground=False))
    cmd = PilotCommand(0.1, 0.05, 0.2, 0.5)
    for _ in range(200):
        assert v.step(cmd, DT) == w.step(cmd, DT) == a.step(cmd, DT)


def test_bad_effect_names_key(tmp_path):
    d = PhysicsVehicle().to_dict()
    d["effects"] = [{"name": "linear_drag", "params": {"d_x_1_s": 9.0}}]
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(SchemaError, match=r"'effects\[0\]\.params\.d_x_1_s'.*plausible range"):
        load_model(p)
    d["effects"] = [{"name": "antigravity", "params": {}}]
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(SchemaError, match=r"'effects\[0\]\.name'"):
        load_model(p)


def test_every_effect_declares_itself():
    assert len(E.EFFECTS) >= 9
    for name, cls in E.EFFECTS.items():
        assert cls.NAME == name and cls.READING and cls.ACTS_ON
        assert cls.MAIN in cls.PARAMS
        e = cls()
        assert set(e.params()) == set(cls.PARAMS)
        assert set(cls.TYPICAL) <= set(cls.PARAMS) and cls.MAIN in cls.TYPICAL
        for k, v in cls.TYPICAL.items():
            assert cls.PARAMS[k].lo <= v <= cls.PARAMS[k].hi


def test_augmented_hybrid_flies_with_force_effects(tmp_path):
    """A hybrid (kinematic) base has no with_effects yet: the overlay adds the effects."""
    from ground.discrepancy.flights import identified_base

    hyb = identified_base(10.0, 50.0)
    aug = tmp_path / "aug.yaml"
    drag = E.LinearDrag(0.5, 0.5, 0.5)
    aug.write_text(yaml.safe_dump(AugmentedVehicle.to_dict(hyb.to_dict(), (drag,))))
    m = load_model(aug)
    for v in (m, hyb):
        v.reset(VehicleState(pos_ned_m=(0, 0, -20.0), on_ground=False))
    cmd = PilotCommand(0.0, math.radians(-10), 0.0, hyb.hover_thrust_norm / math.cos(math.radians(10)))
    for _ in range(int(12 / 0.01)):
        a, b = hyb.step(cmd, 0.01), m.step(cmd, 0.01)
    # the same terminal speed the physics vehicle reaches with this drag
    assert b.vel_ned_m_s[0] == pytest.approx(GRAVITY_M_S2 * math.tan(math.radians(10)) / 0.5, rel=0.05)
    assert a.vel_ned_m_s[0] > 15.0
