"""The shared flight-data path (ground.input_options + ground.flight_select): epoch time
bases, sparse logs refused, accelerometer anti-alias and bias, mode names, per-flight
options, and help text without repeated or empty defaults."""

from __future__ import annotations

import argparse
import json
import re

import numpy as np
import pytest

from ground.cli import SUBCOMMANDS, _available, main
from sitl.command import DefaultsOnceFormatter
from ground.flight_select import FlightError, load_flights
from ground.flightlog import FlightLog, ModeSegment, Series
from ground.identify import FitOptions, fit_hybrid
from ground.input_options import InputOptions, add_input_arguments, input_options_from_args
from ground.validate import validate
from models.experiment import SUBSYSTEMS, fly, identification_experiment, validation_experiment

EPOCH_S = 1.7e9  # a Unix-epoch clock: a float resolves it to 0.24 µs
PM = FitOptions(methods={s: "pm" for s in SUBSYSTEMS})


def _npz(tmp_path, name, rec, t_shift=0.0, every=1):
    t, cols, meta = rec
    log = FlightLog.from_columns(t[::every] + t_shift, {k: v[::every] for k, v in cols.items()}, dict(meta))
    p = tmp_path / f"{name}.npz"
    log.save_npz(p)
    return p


@pytest.fixture(scope="module")
def records():
    rng = np.random.default_rng(5)
    ident = [fly(identification_experiment(s, 10.0, rng=rng), rng=rng) for s in SUBSYSTEMS]
    val = fly(validation_experiment(10.0, rng=rng), rng=rng)
    return ident, val


@pytest.mark.parametrize("window", [None, (0.5, 9.5)])
def test_epoch_stamped_logs_give_one_clean_grid(tmp_path, records, window):
    ident, val = records
    paths = [_npz(tmp_path, f"id{i}", r, EPOCH_S + 13.0 * i) for i, r in enumerate(ident)]
    flights = load_flights(paths, InputOptions(rate_hz=100.0, window_s=window))
    for f in flights:
        assert np.ptp(np.diff(f.t_s)) < 1e-12 and f.dt_s == pytest.approx(0.01, abs=1e-12)
        assert f.meta["input"]["t_offset_s"] == pytest.approx(EPOCH_S, abs=100.0)
    assert flights[0].t_s[0] == pytest.approx(0.0 if window is None else 0.5, abs=1e-9)
    vehicle, _ = fit_hybrid(flights, PM)  # a multi-flight fit: one sample time
    rep = validate(vehicle, load_flights([_npz(tmp_path, "val", val, EPOCH_S)], InputOptions(rate_hz=100.0)))
    for sub in SUBSYSTEMS:  # the ARX baseline's sample time matches the flight's: its row is kept
        assert "arx" in rep.table1[sub], sub


def test_two_flight_fit_cli_at_100_hz_on_epoch_logs(tmp_path, records):
    ident, _ = records
    paths = [str(_npz(tmp_path, f"id{i}", r, EPOCH_S + 20.0 * i)) for i, r in enumerate(ident)]
    out = tmp_path / "m.yaml"
    assert main(["fit", *paths, "--out", str(out), "--rate-hz", "100", "--roll", "pm", "--pitch", "pm",
                 "--yaw-rate", "pm", "--thrust", "pm", "--quiet"]) == 0
    assert out.is_file()


def test_a_1_hz_log_fitted_at_100_hz_is_refused(tmp_path, records, capsys):
    ident, _ = records
    paths = [str(_npz(tmp_path, f"slow{i}", r, every=100)) for i, r in enumerate(ident)]  # 1 Hz telemetry
    out = tmp_path / "m.yaml"
    args = ["fit", *paths, "--out", str(out), "--rate-hz", "100", "--roll", "pm", "--pitch", "pm",
            "--yaw-rate", "pm", "--thrust", "pm", "--quiet", "--max-gap-s", "1.5"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "refused" in err and "1 Hz" in err and not out.exists()
    # written anyway on request (thrust kept from the bundled model: a thrust map from 1 Hz
    # samples cannot hover, which fit refuses on its own)
    assert main(args + ["--thrust", "none", "--accept-flagged", "--json"]) == 0
    verdicts = json.loads(capsys.readouterr().out)["verdicts"]
    codes = {(v["level"], v["code"]) for v in verdicts}
    assert ("error", "sparse_samples") in codes and ("warning", "upsampled") in codes


def _one_sparse(tmp_path, rec, name: str, hz: float):
    """The record with one signal logged at hz (the rest as flown), as a tlog whose throttle
    comes only from a slow stream."""
    t, cols, meta = rec
    every = max(1, int(round(1.0 / (hz * float(np.median(np.diff(t)))))))
    series = {k: Series(t, np.asarray(v, float)) for k, v in cols.items()}
    series[name] = Series(t[::every], np.asarray(cols[name], float)[::every])
    p = tmp_path / f"sparse_{name}.npz"
    FlightLog(series, [], dict(meta)).save_npz(p)
    return str(p)


def test_a_sparse_signal_refuses_only_what_has_a_delay_to_place(tmp_path, records, capsys):
    ident, _ = records
    base = ["--rate-hz", "100", "--roll", "pm", "--pitch", "pm", "--yaw-rate", "pm", "--thrust", "pm", "--quiet",
            "--max-gap-s", "1.5"]
    # thrust commanded at 2 Hz: the static thrust map needs no delay, so nothing is refused for it ...
    thr = [_one_sparse(tmp_path, r, "thrust_ref_norm", 2.0) if i == 3 else str(_npz(tmp_path, f"t{i}", r))
           for i, r in enumerate(ident)]
    out = tmp_path / "thr.yaml"
    assert main(["fit", *thr, "--out", str(out), *base, "--json"]) == 0
    codes = {v["code"] for v in json.loads(capsys.readouterr().out)["verdicts"]}
    assert "sparse_samples" not in codes and out.exists()
    # ... but a first-order thrust model with a dead time is
    assert main(["fit", *thr, "--out", str(tmp_path / "thr2.yaml"), *base, "--thrust-pm", "fopdt"]) == 1
    assert "thrust: thrust_ref_norm is logged at 2 Hz" in capsys.readouterr().err
    # a roll reference at 2 Hz refuses, says how to go on without it, and skipping roll does
    rol = [_one_sparse(tmp_path, r, "roll_ref_rad", 2.0) if i == 0 else str(_npz(tmp_path, f"r{i}", r))
           for i, r in enumerate(ident)]
    assert main(["fit", *rol, "--out", str(tmp_path / "r.yaml"), *base]) == 1
    assert "--roll none keeps the base model's" in capsys.readouterr().err
    assert main(["fit", *rol, "--out", str(tmp_path / "r.yaml"), *base, "--roll", "none"]) == 0


def test_ground_time_in_a_fit_without_airborne_is_flagged(tmp_path):
    from ground import quality

    log, _, _ = _noisy_imu_log((0.0, 0.0, 0.0))  # 3 s on the ground, then 9 s of hover
    p = tmp_path / "rest_then_hover.npz"
    log.save_npz(p)
    for airborne, want in ((False, 3.0), (True, None)):
        flights = load_flights([p], InputOptions(rate_hz=50.0, airborne=airborne))
        got = [v for v in quality.input_verdicts(flights) if v.code == "ground_time"]
        if want is None:
            assert not got
        else:
            (v,) = got
            assert v.level == "warning" and f"{want:.1f} s of the" in v.message and "--airborne" in v.message


def _noisy_imu_log(bias, rate_hz=400.0, grid_hz=50.0, duration_s=12.0):
    """Rest on the ground for 3 s (landed state logged), then hover; the accelerometer at
    rate_hz carries a constant bias, white noise and rotor vibration far above grid_hz."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    g = 9.80665
    slow = np.where(t > 3.0, -g + 0.8 * np.sin(2 * np.pi * 0.5 * t), -g)  # what the model should see
    vib = np.where(t > 3.0, 3.0 * np.sin(2 * np.pi * 0.93 * rate_hz / 2 * t), 0.0)  # near the sensor's Nyquist
    f = {"fx_frd_m_s2": bias[0] + vib + rng.normal(0, 0.3, t.size),
         "fy_frd_m_s2": bias[1] - vib + rng.normal(0, 0.3, t.size),
         "fz_frd_m_s2": slow + bias[2] + vib + rng.normal(0, 0.3, t.size)}
    ta = np.arange(0.0, duration_s, 1.0 / grid_hz / 2)
    series = {k: Series(t, v) for k, v in f.items()}
    series.update({"roll_rad": Series(ta, 0 * ta), "pitch_rad": Series(ta, 0 * ta), "yaw_rad": Series(ta, 0 * ta),
                   "roll_ref_rad": Series(ta, 0 * ta), "thrust_ref_norm": Series(ta, np.where(ta > 3, 0.4, 0.0))})
    meta = {"source": "imu", "airborne_intervals_s": [[3.0, duration_s]]}
    return FlightLog(series, [ModeSegment(0.0, duration_s, "STABILIZE", True)], meta), t, slow


@pytest.mark.parametrize("imu_hz", [200.0, 400.0])
def test_200_hz_noisy_accelerometer_filtered_and_bias_removed(tmp_path, imu_hz):
    from ground import align

    bias = (0.25, -0.15, 0.4)
    log, t, slow = _noisy_imu_log(bias, rate_hz=imu_hz)
    p = tmp_path / "imu.npz"
    log.save_npz(p)
    (u,) = load_flights([p], InputOptions(rate_hz=50.0, airborne=True))
    acc = u.meta["input"]["accelerometer"]
    np.testing.assert_allclose(acc["bias_m_s2"], bias, atol=0.05)
    assert acc["anti_alias"] and "20 ms" in acc["anti_alias"]
    truth = np.interp(u.t_s, t, slow)
    filtered = float(np.sqrt(np.mean((u.cols["fz_frd_m_s2"] - truth) ** 2)))
    (raw,) = align.align(log, 50.0, ["fz_frd_m_s2"], modes=None, airborne=True)
    point = float(np.sqrt(np.mean((raw.cols["fz_frd_m_s2"] - bias[2] - np.interp(raw.t_s, t, slow)) ** 2)))
    assert filtered < 0.25 * point  # point samples alias the vibration into the band


def test_mode_not_in_log_lists_the_modes(tmp_path):
    log, _, _ = _noisy_imu_log((0, 0, 0))
    p = tmp_path / "imu.npz"
    log.save_npz(p)
    with pytest.raises(FlightError, match="mode MANUAL is not in the log; its modes: STABILIZE"):
        load_flights([p], InputOptions(modes=("MANUAL",)))


def test_second_flight_options_default_to_the_first():
    p = argparse.ArgumentParser()
    add_input_arguments(p, InputOptions(airborne=True))
    add_input_arguments(p, prefix="holdout")
    a = p.parse_args(["--column-map", "a.yaml", "--mode", "MANUAL", "--holdout-window", "1:5"])
    first = input_options_from_args(a)
    second = input_options_from_args(a, prefix="holdout")
    assert first.airborne and first.column_map == "a.yaml" and first.window_s is None
    assert second.column_map == "a.yaml" and second.modes == ("MANUAL",) and second.window_s == (1.0, 5.0)
    b = p.parse_args(["--column-map", "a.yaml", "--holdout-column-map", "b.yaml"])
    assert input_options_from_args(b, prefix="holdout").column_map == "b.yaml"


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_help_states_each_default_once_and_never_none(name):
    import importlib

    if name not in _available():
        pytest.skip(f"{name} not installed here")
    p = argparse.ArgumentParser(prog=f"mavquad {name}", formatter_class=DefaultsOnceFormatter)
    try:
        importlib.import_module(SUBCOMMANDS[name][0]).add_arguments(p)
    except ImportError as e:
        pytest.skip(f"{name}: optional dependency missing ({e})")
    fmt = p._get_formatter()
    for action in p._actions:
        if not action.help:
            continue
        text = fmt._expand_help(action)
        assert "(default: None)" not in text, (name, action.option_strings, text)
        assert len(re.findall(r"\(default", text)) <= 1, (name, action.option_strings, text)
        if action.required:
            assert "(default" not in text, (name, action.option_strings, text)
