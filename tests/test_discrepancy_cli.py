"""`mavquad discrepancy` end to end, the hidden-effect generator, localisation and the report."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from ground.cli import main as cli
from ground.discrepancy.flights import fly_hidden
from ground.discrepancy.residuals import localise
from ground.discrepancy.simulate import flight_data, simulate
from models import effects as E
from models.loader import load_model
from models.physics_vehicle import PhysicsVehicle
from models.vehicle import PilotCommand, VehicleState

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import gen_hidden_effect  # noqa: E402


@pytest.fixture(scope="module")
def hidden_drag(tmp_path_factory):
    out = tmp_path_factory.mktemp("hidden")
    assert gen_hidden_effect.main(["--effect", "linear_drag", "--param", "d_x_1_s=0.5", "--out", str(out),
                                   "--duration-s", "20", "--noise", "mocap", "--seed", "2"]) == 0
    return out


def test_cli_names_writes_and_the_augmented_model_flies(hidden_drag, tmp_path, capsys):
    out = tmp_path / "disc"
    rc = cli(["discrepancy", "--model", str(hidden_drag / "base.yaml"), "--flight", str(hidden_drag / "id.npz"),
              "--holdout", str(hidden_drag / "holdout.npz"), "--out", str(out), "--json"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rep["outcome"] == "named: linear_drag"
    named = rep["named"][0]
    assert named["params"]["d_x_1_s"] == pytest.approx(0.5, rel=0.2)
    assert named["stderr"]["d_x_1_s"] > 0
    assert rep["holdout_rmse"]["ax_ned_m_s2"]["after"] < 0.5 * rep["holdout_rmse"]["ax_ned_m_s2"]["before"]
    for f in ("report.txt", "report.json", "residuals_before_after.png", "residual_vs_regime.png", "augmented.yaml"):
        assert (out / f).stat().st_size > 0
    # the augmented model is a VehicleModel carrying the effect, and it flies
    m = load_model(out / "augmented.yaml")
    assert [type(e).__name__ for e in m.effects.effects] == ["LinearDrag"]
    m.reset(VehicleState(pos_ned_m=(0, 0, -5.0), on_ground=False))
    for _ in range(400):
        s = m.step(PilotCommand(0.0, -0.2, 0.0, m.hover_thrust_norm / np.cos(0.2)), 0.005)
    assert 0.5 < s.vel_ned_m_s[0] < 9.8 * np.tan(0.2) / 0.45  # drag limits the speed
    text = (out / "report.txt").read_text()
    assert "linear_drag" in text and "Held-out RMSE" in text


def test_cli_without_holdout_uses_a_time_block_and_reports_none(tmp_path, capsys):
    log = fly_hidden((), 20.0, 50.0, seed=4)
    log.save_npz(tmp_path / "f.npz")
    base = tmp_path / "base.yaml"
    base.write_text(json.dumps(PhysicsVehicle().to_dict()))  # JSON is YAML
    rc = cli(["discrepancy", "--model", str(base), "--flight", str(tmp_path / "f.npz"), "--out",
              str(tmp_path / "o"), "--no-plots"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "no significant missing effect" in text
    assert not (tmp_path / "o" / "augmented.yaml").exists()
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert "time block" in rep["settings"]["holdout"]


def test_cli_user_errors_are_one_line(tmp_path, capsys):
    rc = cli(["discrepancy", "--model", str(tmp_path / "nope.yaml"), "--flight", "x.npz", "--out", str(tmp_path)])
    assert rc == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope.yaml" in err[0]


def test_localisation_points_at_the_regime():
    """Ground-effect residual concentrates with height, worst in the lowest bin; drag residual
    grows with speed. (On a route of legs, height, speed and time into the flight are partly
    confounded -- fast dashes fly high -- so for drag only the per-bin growth is asserted.)"""
    d = flight_data(fly_hidden((E.GroundEffect(0.25),), 20.0, 50.0, seed=1))
    loc = localise(d, simulate(PhysicsVehicle(), d))
    etas = {r: loc.by_regime[r]["az_ned_m_s2"]["eta2"] for r in loc.by_regime}
    assert max(etas, key=etas.get) == "height_m", etas
    assert int(np.argmax(loc.by_regime["height_m"]["az_ned_m_s2"]["bin_rms"])) == 0
    d = flight_data(fly_hidden((E.LinearDrag(0.5, 0.5, 0.0),), 20.0, 50.0, seed=1))
    loc = localise(d, simulate(PhysicsVehicle(), d))
    rms = loc.by_regime["speed_m_s"]["ax_ned_m_s2"]["bin_rms"]
    assert rms[-1] > 3 * rms[0]
    # wind is a constant push: its residual lives in the lowest frequency band
    d = flight_data(fly_hidden((E.Wind(3.0, 0.0),), 20.0, 50.0, seed=1))
    loc = localise(d, simulate(PhysicsVehicle(), d))
    assert loc.bands["ax_ned_m_s2"][0] > 0.5
