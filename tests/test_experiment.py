"""Experiment design: excitation signals and flights of the physics vehicle."""

from __future__ import annotations

import numpy as np
import pytest

from ground.flightlog import FlightLog
from models import signals
from models.experiment import (FlightRecord, NoiseSpec, fly, identification_experiment, validation_experiment)


def test_signals_shapes_and_bounds():
    rng = np.random.default_rng(0)
    n = 1000
    for x in (signals.steps(10, 100, 0.2, 1.0), signals.doublets(10, 100, 0.2, 0.3, 1.0),
              signals.prbs(10, 100, 0.2, 0.2, rng), signals.chirp(10, 100, 0.2, 0.1, 3.0),
              signals.multisine(10, 100, 0.2, 0.1, 2.0, 8, rng), signals.smoothed_random(10, 100, 0.2, 0.5, rng)):
        assert x.shape == (n,)
        assert np.max(np.abs(x)) <= 0.2 + 1e-12
        assert np.max(np.abs(x)) > 0.1
    # PRBS switches only on its 0.2 s grid
    p = signals.prbs(10, 100, 1.0, 0.2, np.random.default_rng(1))
    switches = np.nonzero(np.diff(p))[0] + 1
    assert len(switches) > 5 and np.all(switches % 20 == 0)
    # steps: 0, +A, 0, -A held 1 s each
    s = signals.steps(4, 100, 0.3, 1.0)
    assert s[50] == 0.0 and s[150] == 0.3 and s[250] == 0.0 and s[350] == -0.3


def test_roll_flight_stays_airborne_and_follows_reference():
    exp = identification_experiment("roll", duration_s=15.0, rng=np.random.default_rng(2))
    log = FlightLog.from_columns(*fly(exp))
    z = log.series["z_ned_m"].v
    assert np.all(z < -4.0)
    roll, ref = log.series["roll_rad"].v, log.series["roll_ref_rad"].v
    assert np.std(ref) > 0.08
    # the closed loop tracks the reference after its dead time and lag (~65 + 95 ms)
    corr = [np.corrcoef(ref[: len(ref) - k], roll[k:])[0, 1] for k in range(40)]
    assert 8 <= int(np.argmax(corr)) <= 25 and max(corr) > 0.95
    # only roll is excited: pitch and yaw stay near their hold values
    assert np.max(np.abs(log.series["pitch_rad"].v)) < 0.02
    assert log.meta["subsystems"] == ["roll"] and log.meta["rate_hz"] == 100.0
    t = log.series["roll_rad"].t_s
    assert np.allclose(np.diff(t), 0.01)


def test_noise_is_added_to_responses_only(tmp_path):
    exp = validation_experiment(duration_s=5.0, rng=np.random.default_rng(3))
    clean = FlightLog.from_columns(*fly(exp))
    noisy = FlightLog.from_columns(*fly(exp, noise=NoiseSpec.mocap(), rng=np.random.default_rng(4)))
    d = noisy.series["roll_rad"].v - clean.series["roll_rad"].v
    assert np.std(d) == pytest.approx(0.003, rel=0.15)
    assert np.array_equal(noisy.series["roll_ref_rad"].v, clean.series["roll_ref_rad"].v)
    path = tmp_path / "f.npz"
    noisy.save_npz(path)
    back = FlightLog.load_npz(path)
    assert np.array_equal(back.series["thrust_n"].v, noisy.series["thrust_n"].v)
    assert back.meta["noise"]["angle_rad"] == 0.003


def test_thrust_flight_records_truth_thrust():
    log = FlightLog.from_columns(*fly(identification_experiment("thrust", duration_s=8.0, rng=np.random.default_rng(5))))
    thr, cmd = log.series["thrust_n"].v, log.series["thrust_ref_norm"].v
    # thrust = thrust_norm x thrust_max after a short motor lag: the mean ratio holds
    assert np.mean(thr) == pytest.approx(np.mean(cmd) * log.meta["thrust_max_n"], rel=0.01)
    assert np.mean(thr) == pytest.approx(log.meta["mass_kg"] * 9.80665, rel=0.02)


def test_model_layer_flight_is_plain_arrays():
    """models/ does not depend on ground/: a flight is a FlightRecord of arrays, which the
    ground side takes as it is (uniform_from_log) or turns into a FlightLog."""
    import subprocess
    import sys

    from ground.identify import uniform_from_log

    rec = fly(identification_experiment("pitch", duration_s=3.0, rng=np.random.default_rng(6)))
    assert isinstance(rec, FlightRecord) and rec.meta["subsystems"] == ["pitch"]
    assert all(v.shape == rec.t_s.shape for v in rec.columns.values())
    u = uniform_from_log(rec)
    assert np.array_equal(u.t_s, rec.t_s) and np.array_equal(u.cols["pitch_rad"], rec.columns["pitch_rad"])
    code = "import sys, models.experiment; sys.exit(any(m.startswith('ground') for m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0
