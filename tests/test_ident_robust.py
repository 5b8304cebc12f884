"""Identification that refuses or flags what a user cannot trust (issue #11 items 1-4), on
synthetic data: a thrust map at the weight at zero throttle, a low-lag attitude loop, a
parameter pushed to its bound, subsystems a log cannot support, and the fitted model
taking off and holding 3 m in the emulator."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from ground.cli import main
from ground.flightlog import FlightLog
from ground.identify import (PASS_THROUGH, FitOptions, Uniform, base_subsystem, fit_fopdt, fit_gp, fit_hybrid,
                             fit_static, rmse, trivial_predictions, uniform_from_log)
from ground.thrust_map import hover_verdict
from hover_support import hover
from models.experiment import SUBSYSTEMS, fly, identification_experiment, validation_experiment
from models.hybrid import HybridConfig, HybridVehicle, Subsystem, solve_hover
from models.loader import DATA_DIR, load_model
from models.process import Fopdt, StaticGain
from models.schema import SchemaError, dump_document
from models.vehicle import GRAVITY_M_S2

FAST = FitOptions(gp_n_max=200, gp_hyper_subset=None, gp_restarts=1,
                  gp_candidates={"roll": (4,), "pitch": (4,), "yaw_rate": (4,), "thrust": (1,)})
PM_ONLY = {s: "pm" for s in SUBSYSTEMS}


def _steps(rng, n, amp, hold=(30, 100)):
    u, k = np.zeros(n), 0
    while k < n:
        h = int(rng.integers(*hold))
        u[k:k + h] = rng.uniform(-amp, amp)
        k += h
    return u


def test_low_lag_roll_gives_a_sane_fopdt_that_beats_the_trivial_predictors():
    """Tp = 5 ms at 100 Hz, no delay: the response barely lags the reference (the first-order
    ARX start had a ~ 1 here and ended at K -0.99, Tp 10 s, all at bounds)."""
    rng = np.random.default_rng(1)
    dt, n = 0.01, 3000
    u = _steps(rng, n, 0.3)
    y = Fopdt(1.0, 0.005, 0.0, 0.0).simulate(u, dt, 0.0) + rng.normal(0.0, 0.002, n)
    f = fit_fopdt([(u, y)], dt)
    assert f.model.k == pytest.approx(1.0, abs=0.01)
    assert f.model.tp_s < 0.02 and f.model.td_s < 0.01
    assert f.at_bounds == {}
    assert all(math.isfinite(f.stderr[p]) for p in ("k", "tp_s", "bias"))
    yhat = f.model.simulate(u, dt, y[0])
    for name, p in trivial_predictions("roll", u, y).items():
        assert rmse(yhat, y) < 0.5 * rmse(p, y), name


def test_parameter_at_a_bound_is_reported():
    """A lag far beyond the search box (Tp 60 s against an upper bound of 10 s)."""
    rng = np.random.default_rng(2)
    dt, n = 0.01, 2000
    u = _steps(rng, n, 0.3)
    y = Fopdt(1.0, 60.0, 0.05, 0.0).simulate(u, dt, 0.0) + rng.normal(0.0, 1e-4, n)
    f = fit_fopdt([(u, y)], dt)
    assert f.at_bounds.get("tp_s", "").startswith("upper")
    assert f.stderr["tp_s"] == math.inf


def _thrust_only(thrust_n, u, dt=0.01, mass=0.5):
    t = np.arange(len(u)) * dt
    return Uniform(t, {"thrust_ref_norm": u, "thrust_n": thrust_n}, {"mass_kg": mass})


def test_thrust_at_weight_at_zero_throttle_is_refused_never_hover_zero():
    """A STABILIZE-like log: the thrust estimate sits at the weight whatever the throttle
    (on the ground, or too little throttle variation): no hover crossing with a margin."""
    rng = np.random.default_rng(3)
    n, mass = 3000, 0.5
    u = 0.3 + 0.1 * _steps(rng, n, 1.0)
    w = mass * GRAVITY_M_S2
    f = _thrust_only(w + rng.normal(0.0, 0.3, n), u, mass=mass)
    with pytest.raises(ValueError, match="cannot hover.*thrust at (zero|full) command"):
        fit_hybrid([f], FitOptions(**{**FAST.__dict__, "methods": {"thrust": "both"}}))


def test_cli_refuses_the_unflyable_thrust_map_in_one_line(tmp_path, capsys):
    rng = np.random.default_rng(3)
    n, mass = 3000, 0.5
    u = 0.3 + 0.1 * _steps(rng, n, 1.0)
    path = tmp_path / "stabilize.npz"
    FlightLog.from_columns(np.arange(n) * 0.01, {"thrust_ref_norm": u, "thrust_n": mass * GRAVITY_M_S2
                                                 + rng.normal(0.0, 0.3, n)}, {"mass_kg": mass}).save_npz(path)
    out = tmp_path / "m.yaml"
    assert main(["fit", str(path), "--out", str(out), "--thrust", "pm", "--quiet"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot hover" in err and "hover thrust 0.000" not in err
    assert not out.exists()


def test_hover_solve_needs_a_crossing_with_margin():
    w = 0.5 * GRAVITY_M_S2
    assert solve_hover(Subsystem("pm", StaticGain(10.0, 0.0)), w) == (pytest.approx(w / 10.0), "")
    # at least the weight at zero command: no hover, whatever a bisection would collapse to
    u, why = solve_hover(Subsystem("pm", StaticGain(1.0, w)), w)
    assert why.startswith("thrust at zero command") and u == 0.0
    u, why = solve_hover(Subsystem("pm", StaticGain(1.0, 0.0)), w)
    assert why.startswith("thrust at full command")
    # a racing quad hovering at 10 %, a heavy one at 70 %: both hover, with a realistic margin
    for hover_frac in (0.1, 0.7):
        u, why = solve_hover(Subsystem("pm", StaticGain(w / hover_frac, 0.0)), w, margin_n=0.05 * w)
        assert why == "" and u == pytest.approx(hover_frac)
    # a crossing closer to the end than the map's noise is no hover either
    assert solve_hover(Subsystem("pm", StaticGain(10.0, w - 0.2)), w, margin_n=0.5)[1]
    assert not solve_hover(Subsystem("pm", StaticGain(10.0, w - 0.8)), w, margin_n=0.5)[1]


def test_thrust_gp_at_the_weight_everywhere_cannot_hover():
    """A GP-NARX trained where the thrust estimate sat at the weight whatever the command
    (the ArduCopter STABILIZE case) gives the weight at zero throttle: hover_problem is set,
    a model file flying it is refused, the process model beside it can hover."""
    rng = np.random.default_rng(4)
    dt, n, mass = 0.01, 2500, 0.5
    w = mass * GRAVITY_M_S2
    u = 0.4 + 0.05 * _steps(rng, n, 1.0, hold=(5, 15))
    thrust = w + rng.normal(0.0, 0.05, n)
    g = fit_gp([(u, thrust)], dt, lags=2, n_max=150, hyper_subset=None, restarts=1, rng=rng)
    sub = Subsystem("gp", StaticGain(10.0, w - 4.0), g.model, g.dt_s)
    att = Subsystem("pm", Fopdt(1.0, 0.05, 0.02))
    v = HybridVehicle(HybridConfig(att, att, att, sub, mass_kg=mass))
    assert v.hover_problem
    assert v.with_use({"thrust": "pm"}).hover_problem == ""
    with pytest.raises(SchemaError, match="subsystems.thrust"):
        HybridVehicle.from_dict(v.to_dict())


@pytest.fixture(scope="module")
def synthetic():
    rng = np.random.default_rng(21)
    ident = [fly(identification_experiment(s, 14.0, rng=rng), rng=rng) for s in SUBSYSTEMS]
    val = fly(validation_experiment(14.0, rng=rng), rng=rng)
    return [uniform_from_log(f) for f in ident], uniform_from_log(val)


def _without(u: Uniform, *names) -> Uniform:
    return Uniform(u.t_s, {k: v for k, v in u.cols.items() if k not in names}, dict(u.meta))


@pytest.mark.parametrize("rate_hz", [100.0, 200.0])
def test_the_gp_sample_time_is_the_same_at_any_grid_rate(rate_hz):
    """GP-NARX candidates are sample times (decimations of a 100 Hz grid), not decimations of
    whatever grid the log came on: a 200 Hz log's roll GP samples at 0.04 s, as a 100 Hz one's."""
    rng = np.random.default_rng(4)
    f = uniform_from_log(fly(identification_experiment("roll", 10.0, rate_hz=rate_hz, rng=rng), rng=rng))
    opts = replace(FAST, methods={"roll": "gp", "pitch": "none", "yaw_rate": "none", "thrust": "none"})
    _, summary = fit_hybrid([f], opts)
    assert summary.rows["roll"]["gp"]["sample_time_s"] == pytest.approx(0.04)


def test_subsystem_without_its_signals_is_kept_from_the_base_model(synthetic):
    ident, _ = synthetic
    flights = [_without(f, "yaw_rate_ref_rad_s") for f in ident]
    vehicle, summary = fit_hybrid(flights, FitOptions(methods=PM_ONLY))
    base = load_model(DATA_DIR / "hybrid_default.yaml")
    assert "yaw_rate" not in summary.rows and set(summary.rows) == {"roll", "pitch", "thrust"}
    assert "yaw_rate_ref_rad_s" in summary.kept["yaw_rate"]["reason"]
    assert "hybrid_default.yaml" in summary.kept["yaw_rate"]["source"]
    assert vehicle.config.yaw_rate == base.config.yaw_rate
    assert "yaw_rate: skipped" in vehicle.config.notes and "hybrid_default.yaml" in vehicle.config.notes


def test_subsystem_none_with_no_base_is_the_documented_pass_through(synthetic):
    ident, _ = synthetic
    opts = FitOptions(methods={**PM_ONLY, "roll": "none", "thrust": "none"}, base=None)
    vehicle, summary = fit_hybrid(ident, opts)
    assert vehicle.config.roll.pm == StaticGain(1.0, 0.0) and summary.kept["roll"]["source"].startswith("pass-through")
    # thrust pass-through hovers at half command: "thrust none" reads no thrust data
    assert vehicle.hover_thrust_norm == pytest.approx(0.5)


@pytest.mark.parametrize("hover", [0.1, 0.7])
def test_a_pass_through_thrust_hovers_where_the_vehicle_flew(hover):
    # a thrust fit the data refused, no base: the map must not put a 10 % or 70 % hover at 0.5
    s, source = base_subsystem("thrust", None, 0.03, 9.81, hover_at=hover)
    assert source == PASS_THROUGH and s.pm.k * hover == pytest.approx(0.03 * 9.81) and s.pm.bias == 0.0
    assert base_subsystem("thrust", None, 0.03, 9.81)[0].pm.k == pytest.approx(2 * 0.03 * 9.81)


def test_fitted_model_takes_off_and_holds_3m_in_the_emulator(synthetic, tmp_path):
    ident, _ = synthetic
    vehicle, summary = fit_hybrid(ident, FAST)
    assert not summary.kept  # everything identifiable here
    r = hover(vehicle, tmp_path)
    assert r.ok(0.5, 20.0), r


def test_cli_yaw_rate_none_and_base(synthetic, tmp_path, capsys):
    ident, _ = synthetic
    paths = []
    for i, f in enumerate(ident):
        p = tmp_path / f"f{i}.npz"
        FlightLog.from_columns(f.t_s, f.cols, f.meta).save_npz(p)
        paths.append(str(p))
    base = tmp_path / "base.yaml"
    dump_document(load_model(DATA_DIR / "hybrid_default.yaml").to_dict(), base)
    out = tmp_path / "m.yaml"
    rc = main(["fit", *paths, "--out", str(out), "--roll", "pm", "--pitch", "pm", "--thrust", "pm",
               "--yaw-rate", "none", "--base", str(base), "--json"])
    cap = capsys.readouterr()
    assert rc == 0
    js = json.loads(cap.out.strip().splitlines()[-1])
    assert js["kept_from_base"]["yaw_rate"]["source"] == f"base model {base}"
    assert isinstance(js["verdicts"], list)
    for sub in ("roll", "pitch", "thrust"):
        h = js["subsystems"][sub]["holdout"]
        assert h["beats_trivial"]["pm"] and h["scores"]["pm"]["rmse"] < h["scores"]["mean"]["rmse"]
    assert "kept yaw_rate" in cap.err
    m = load_model(out)
    assert m.config.yaw_rate == load_model(base).config.yaw_rate and "yaw_rate: not fitted" in m.config.notes
    assert main(["fit", *paths, "--out", str(out), "--base", str(tmp_path / "nope.yaml")]) == 1
    assert "--base" in capsys.readouterr().err


def test_a_fit_that_does_not_beat_the_trivial_predictors_is_flagged_and_not_flown():
    """Roll that does not follow its reference at all (noise about a trim): no fit can beat
    output = mean; it is flagged and fly-auto keeps roll from the base model instead."""
    rng = np.random.default_rng(5)
    n = 4000
    u = _steps(rng, n, 0.2)
    y = 0.01 + rng.normal(0.0, 0.02, n)
    f = Uniform(np.arange(n) * 0.01, {"roll_ref_rad": u, "roll_rad": y}, {})
    vehicle, summary = fit_hybrid([f], FitOptions(methods={"roll": "pm"}, base=None))
    h = summary.rows["roll"]["holdout"]
    assert h["beats_trivial"] == {"pm": False} and summary.rows["roll"]["flies"] == "base"
    assert any(v.code == "no_better_than_trivial" and v.message.startswith("roll: pm does not beat the trivial predictors")
               for v in summary.verdicts)
    assert summary.kept["roll"]["reason"].startswith("no fitted method beats")
    assert vehicle.config.roll.pm == StaticGain(1.0, 0.0)
    assert "flagged: roll: pm does not beat" in vehicle.config.notes
    # the three subsystems without signals came from the pass-through too
    assert set(summary.kept) == {"roll", "pitch", "yaw_rate", "thrust"}


def _altitude_hold_flight(seed=7, n=6000, dt=0.01, mass=0.5, u_h=0.4, dist_frac=0.1, tau_d_s=2.0):
    """A closed-loop altitude hold (PID on height, thrust = u_h (g + a) / g, as an autopilot
    flies it) of a vehicle whose rotor thrust is w u / u_h (zero at zero command, 30 ms
    lag), pushed by a slow vertical disturbing force the loop corrects: -m f_z (what a log
    gives as thrust) is rotor thrust + disturbance, and the command follows the disturbance."""
    rng = np.random.default_rng(seed)
    w = mass * GRAVITY_M_S2
    a_d = math.exp(-dt / tau_d_s)
    d = z = vz = integ = 0.0
    t_rotor = w
    u_log, f_log = np.empty(n), np.empty(n)
    for k in range(n):
        d = a_d * d + math.sqrt(1 - a_d ** 2) * dist_frac * w * rng.normal()
        e = 1.0 - z
        integ += e * dt
        u = min(max(u_h * (GRAVITY_M_S2 + 4.0 * e - 3.0 * vz + integ) / GRAVITY_M_S2, 0.0), 1.0)
        t_rotor += (w * u / u_h - t_rotor) * dt / 0.03
        f = t_rotor + d
        acc = f / mass - GRAVITY_M_S2
        z, vz = z + vz * dt + 0.5 * acc * dt * dt, vz + acc * dt
        u_log[k], f_log[k] = u, f + rng.normal(0.0, 0.02 * w)
    return Uniform(np.arange(n) * dt, {"thrust_ref_norm": u_log, "thrust_n": f_log}, {"mass_kg": mass}), w, u_h


def test_closed_loop_flat_thrust_map_is_not_flown_and_the_model_hovers(tmp_path):
    """The nanobench figure-8 defect: in closed loop the command moves against the
    disturbance it corrects, so the free fit of a narrow command range is flat and gives
    most of the weight at zero command; flown, the model has a fraction of the altitude
    authority and overshoots. fit replaces it (through zero, or the base's shape at the
    flown hover), does not fly the GP trained on the same data, and the model holds 3 m."""
    f, w, u_h = _altitude_hold_flight()
    free = fit_static([(f.cols["thrust_ref_norm"], f.cols["thrust_n"])])
    assert free.model.bias > 0.5 * w  # the defect: most of the weight at zero command
    opts = FitOptions(**{**FAST.__dict__, "methods": {"thrust": "both"}})
    vehicle, summary = fit_hybrid([f], opts)
    codes = {v.code for v in summary.verdicts}
    assert "thrust_map_flat" in codes and "hover_inconsistent" not in codes
    assert summary.rows["thrust"]["pm"]["params"]["bias"] == 0.0  # refitted through zero
    assert summary.rows["thrust"]["pm"]["free_fit"]["params"]["bias"] == pytest.approx(free.model.bias, rel=0.2)
    # the GP trained on the same data has the same flat slope: flagged, never flown
    assert "gp_thrust_flat" in codes and summary.rows["thrust"]["flies"] != "gp"
    assert vehicle.config.thrust.use == "pm"
    assert vehicle.hover_thrust_norm == pytest.approx(u_h, abs=0.02)  # where the vehicle flew
    # the fitted model's altitude authority is the vehicle's (a flat map's is a fraction)
    k_flown = vehicle.config.thrust.pm.k
    assert k_flown * vehicle.hover_thrust_norm / w > 0.5 > free.model.k * u_h / w
    assert hover(vehicle, tmp_path).ok(0.5, 20.0)
    # the defect itself: the free map flown (same hover) does not hold the band
    flat = HybridVehicle(replace(vehicle.config, thrust=Subsystem("pm", free.model)))
    assert not hover(flat, tmp_path).ok(0.5, 20.0)


def test_thrust_kept_from_the_base_hovers_where_the_vehicle_flew():
    """base_subsystem given the flown hover stretches the base's command axis onto it."""
    base = load_model(DATA_DIR / "hybrid_default.yaml")
    mass = 1.3
    w = mass * GRAVITY_M_S2
    for at in (0.1, 0.7):
        sub, source = base_subsystem("thrust", base, mass, GRAVITY_M_S2, hover_at=at)
        assert solve_hover(sub, w) == (pytest.approx(at), "")
        assert f"the flown {at:.3f}" in source
    sub, _ = base_subsystem("thrust", base, mass, GRAVITY_M_S2)
    assert solve_hover(sub, w)[0] == pytest.approx(base.hover_thrust_norm)


def test_hover_far_from_the_flown_command_is_flagged():
    rng = np.random.default_rng(9)
    u = 0.6 + rng.normal(0.0, 0.01, 2000)
    assert hover_verdict(0.6, u, "the model") is None
    v = hover_verdict(0.45, u, "the model")
    assert v.code == "hover_inconsistent" and "flew at 0.600" in v.message
