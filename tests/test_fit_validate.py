"""Fit and validate on synthetic flights of the physics vehicle (short flights, small GPs;
the full-size numbers are in tools/ident_report.py), and the two CLIs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ground.cli import main
from ground.flightlog import FlightLog
from ground.identify import FitOptions, fit_hybrid, uniform_from_log
from ground.validate import THESIS, validate
from models.experiment import SUBSYSTEMS, NoiseSpec, fly, identification_experiment, validation_experiment

FAST = FitOptions(gp_n_max=250, gp_hyper_subset=None, gp_restarts=1,
                  gp_candidates={"roll": (4,), "pitch": (4,), "yaw_rate": (4,), "thrust": (1,)})


def _flights(noise, seed, duration_s=25.0):
    rng = np.random.default_rng(seed)
    ident = [fly(identification_experiment(s, duration_s, rng=rng), noise=noise, rng=rng) for s in SUBSYSTEMS]
    val = fly(validation_experiment(duration_s, rng=rng), noise=noise, rng=rng)
    return ident, val


@pytest.fixture(scope="module", params=["noise-free", "mocap-noise"])
def fitted(request):
    noise = NoiseSpec.mocap() if request.param == "mocap-noise" else None
    ident, val = _flights(noise, 11)
    vehicle, summary = fit_hybrid([uniform_from_log(f) for f in ident], FAST)
    return request.param, vehicle, summary, validate(vehicle, uniform_from_log(val))


def test_gp_narx_lags_are_the_thesis_L2_by_default(fitted):
    _, vehicle, summary, _ = fitted
    assert {summary.rows[s]["gp"]["lags"] for s in SUBSYSTEMS} == {2}


def test_gp_narx_lags_are_configurable():
    ident, _ = _flights(None, 3, duration_s=12.0)
    opts = FitOptions(gp_n_max=120, gp_hyper_subset=None, gp_restarts=1, lags=3, methods={"roll": "gp"},
                      gp_candidates={"roll": (4,)})
    _, summary = fit_hybrid([uniform_from_log(ident[0])], opts)
    assert summary.rows["roll"]["gp"]["lags"] == 3


def test_gp_means_and_symmetry_per_subsystem(fitted):
    """Defaults: every subsystem's GP sits on its process model; roll, pitch and yaw rate
    are odd about the trim (u = 0, y = the process model's bias), thrust (0..1 -> N) is not."""
    _, vehicle, summary, _ = fitted
    for sub in ("roll", "pitch", "yaw_rate"):
        narx = vehicle.config.subsystem(sub).gp
        assert summary.rows[sub]["gp"]["mean"] == "pm"
        assert narx.odd_about == [vehicle.config.subsystem(sub).pm.bias, 0.0]
        assert narx.coef is not None
    thrust = vehicle.config.thrust.gp
    assert summary.rows["thrust"]["gp"]["mean"] == "pm"
    assert thrust.odd_about is None
    # the static gain T = k u + bias as the mean: k on the latest command, the bias constant
    assert thrust.coef[thrust.lags] == vehicle.config.thrust.pm.k and thrust.coef0 == vehicle.config.thrust.pm.bias


def test_all_gp_vehicle_round_trips_bit_identically(fitted, tmp_path):
    """The fitted model with odd, process-model-mean GPs for every subsystem: saved and
    loaded, the all-GP vehicle flies bit-identically."""
    from models.loader import load_model
    from models.schema import dump_document
    from models.vehicle import PilotCommand, VehicleState

    _, vehicle, _, _ = fitted
    v = vehicle.with_use({s: "gp" for s in SUBSYSTEMS})
    path = tmp_path / "m.yaml"
    dump_document(v.to_dict(), path)
    w = load_model(path)
    assert w.to_dict() == v.to_dict() and w.config.yaw_rate.gp.odd_about == v.config.yaw_rate.gp.odd_about
    air = VehicleState(pos_ned_m=(0.0, 0.0, -10.0), on_ground=False)
    v.reset(air)
    w.reset(air)
    for r in np.random.default_rng(3).uniform(-0.2, 0.2, 300):
        cmd = PilotCommand(float(r), float(-r), float(3 * r), 0.45)
        assert v.step(cmd, 0.0025) == w.step(cmd, 0.0025)


def test_recovered_process_models_are_physical(fitted):
    _, vehicle, summary, _ = fitted
    roll = vehicle.config.roll.pm
    # closed-loop attitude of the physics vehicle: unit gain, ~0.1 s lag, ~65 ms dead time
    assert roll.k == pytest.approx(1.0, abs=0.06)
    assert 0.05 < roll.tp_s < 0.15 and 0.03 < roll.td_s < 0.1
    assert vehicle.hover_thrust_norm == pytest.approx(0.4457, abs=0.01)
    assert all(v > 0 for v in summary.rows["roll"]["pm"]["stderr"].values())


def test_validation_beats_the_thesis_tables(fitted):
    name, _, _, rep = fitted
    t1, t2 = THESIS["table1"], THESIS["table2"]
    for sub in ("roll", "pitch", "yaw_rate"):
        assert rep.table1[sub]["pm"]["rmse"] <= t1["pm"][sub], (name, sub)
        assert rep.table1[sub]["gp"]["rmse"] <= t1["gp"][sub], (name, sub)
    assert rep.table1["thrust"]["gp"]["rmse"] <= t1["gp"]["thrust"]
    for axis in ("ax", "ay", "az"):
        assert rep.table2["hybrid"][axis] <= 0.18, (name, axis)
        # every subsystem a GP-NARX, yaw integrated from the GP's yaw rate: a free-run yaw-rate
        # offset would rotate the horizontal accelerations (odd GP on the process model: none)
        assert rep.table2["gp"][axis] <= 0.18, (name, axis)
    # noise-free must do far better than a real vehicle
    if name == "noise-free":
        assert rep.table1["roll"]["pm"]["rmse"] < 0.3 * t1["pm"]["roll"]
        assert rep.table1["thrust"]["gp"]["rmse"] < 0.1 * t1["gp"]["thrust"]
    assert set(rep.table1["roll"]) == {"pm", "gp", "arx"}
    js = rep.to_json()
    assert json.loads(json.dumps(js))["table1"]["roll"]["pm"]["rmse"] == rep.table1["roll"]["pm"]["rmse"]


def test_cli_fit_then_validate(tmp_path, capsys):
    ident, val = _flights(None, 12, duration_s=12.0)
    paths = []
    for i, f in enumerate(ident):
        p = tmp_path / f"ident_{i}.npz"
        FlightLog.from_columns(*f).save_npz(p)
        paths.append(str(p))
    vpath = tmp_path / "val.npz"
    FlightLog.from_columns(*val).save_npz(vpath)
    model = tmp_path / "m.yaml"
    rc = main(["fit", *paths, "--out", str(model), "--roll", "pm", "--pitch", "pm", "--yaw-rate", "pm",
               "--thrust", "pm", "--json"])
    out = capsys.readouterr()
    assert rc == 0 and model.exists()
    assert "fit roll" in out.err  # progress on stderr
    summary = json.loads(out.out.strip().splitlines()[-1])
    assert summary["subsystems"]["roll"]["pm"]["params"]["type"] == "fopdt"
    rc = main(["validate", str(model), str(vpath), "--json", "--plots", str(tmp_path / "plots")])
    out = capsys.readouterr()
    assert rc == 0
    rep = json.loads(out.out)
    assert rep["table1"]["pitch"]["pm"]["rmse"] < 0.017
    assert rep["table2"]["hybrid"]["az"] < 0.18
    assert (tmp_path / "plots" / "error_roll.png").stat().st_size > 1000
    assert len(rep["plots"]) == 7
    rc = main(["validate", str(model), str(vpath)])
    text = capsys.readouterr().out
    assert rc == 0 and "Table I" in text and "Table II" in text


def test_cli_bad_input_is_one_line_and_nonzero(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "m.yaml")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing.npz" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: hybrid\nschema_version: 1\nmass_kg: 1.0\n")
    assert main(["validate", str(bad), str(tmp_path / "x.npz")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "subsystems" in err
    assert main(["fit", str(bad), "--out", str(tmp_path / "m.yaml"), "--window", "a:b"]) == 1
    assert "--window" in capsys.readouterr().err
