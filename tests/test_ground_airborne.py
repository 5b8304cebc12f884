"""Airborne time from the autopilot's landed state, else from the data (ground.airborne):
synthetic flights of vehicles hovering at 10 % and 70 % throttle, with and without a landed
state, one that never touches the ground, and the shipped real / RotorPy logs."""

from __future__ import annotations

import numpy as np
import pytest

from ground.airborne import detect
from ground.flightlog import FlightLog, MissingSignals, ModeSegment, Series

G = 9.80665


def _flight(hover: float, seed: int = 0, takeoff_s: float = 3.0, land_s: float = 17.0, rate_hz: float = 200.0,
            start_in_air: bool = False, idle_vibration_m_s2: float = 0.0, spool_s: float = 0.0,
            climb_m: float = 2.0, height_noise_m: float = 2e-3) -> FlightLog:
    """On the ground (throttle at idle), take-off, manoeuvres, landing, ground again.

    In the air the specific force follows the thrust (f_z = -g u / hover) and the attitude
    controller's corrections; on the ground the accelerometer reads gravity plus noise.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 20.0, 1.0 / rate_hz)
    air = (t >= takeoff_s) & (t < land_s) if not start_in_air else t < land_s
    # the pilot's throttle: idle at 30 % of hover on the ground, around hover in the air
    u = np.where(air, hover * (1.0 + 0.15 * np.sin(2 * np.pi * 0.4 * t) + 0.05 * rng.normal(size=t.size)),
                 0.3 * hover)
    if spool_s > 0:  # the rotors spool up to hover on the ground before lift-off, and down after touch-down
        ramp = np.clip(1.0 - np.where(t < takeoff_s, takeoff_s - t, t - land_s) / spool_s, 0.0, 1.0)
        u = np.where(air, u, hover * (0.3 + 0.7 * ramp))
    fz = np.where(air, -G * u / hover, -G) + rng.normal(0.0, 0.02, t.size)
    # motors idling on the ground (armed, before take-off and after landing) shake the IMU
    fz += np.where(~air & (t > 1.0), idle_vibration_m_s2 * np.sin(2 * np.pi * 0.37 * rate_hz * t), 0.0)
    roll = np.where(air, 0.05 * np.sin(2 * np.pi * 0.7 * t), 0.0) + rng.normal(0.0, 1e-3, t.size)
    fy = np.where(air, G * np.sin(roll), 0.0) + rng.normal(0.0, 0.02, t.size)
    fx = rng.normal(0.0, 0.02, t.size)
    climb = np.clip(np.minimum(t - takeoff_s, land_s - t), 0.0, climb_m) if not start_in_air else np.full(t.size, 1.0)
    z = -np.where(air, climb, 0.0) + rng.normal(0.0, height_noise_m, t.size)
    series = {"thrust_ref_norm": Series(t, u), "fx_frd_m_s2": Series(t, fx), "fy_frd_m_s2": Series(t, fy),
              "fz_frd_m_s2": Series(t, fz), "roll_rad": Series(t, roll), "pitch_rad": Series(t, 0.0 * t),
              "z_ned_m": Series(t[::4], z[::4])}
    return FlightLog(series, [ModeSegment(0.0, float(t[-1]), "STABILIZE", True)], {"source": f"hover {hover}"})


@pytest.mark.parametrize("hover", [0.10, 0.70])
def test_from_the_data_for_any_hover_throttle(hover):
    a = detect(_flight(hover))
    assert a.source == "at_rest"
    (t0, t1), = a.intervals_s
    assert t0 == pytest.approx(3.0, abs=0.2) and t1 == pytest.approx(17.0, abs=0.2)


@pytest.mark.parametrize("hover", [0.10, 0.70])
def test_without_height_the_accelerometer_alone(hover):
    log = _flight(hover, seed=1)
    del log.series["z_ned_m"]
    (t0, t1), = detect(log).intervals_s
    assert t0 == pytest.approx(3.0, abs=0.2) and t1 == pytest.approx(17.0, abs=0.2)


def test_idling_on_the_ground_is_not_flight():
    # armed with the motors idling from 1 s: the accelerometer shakes as much as in flight,
    # but with a third of the hover command |f| stays at g: the ground carries the weight
    (t0, t1), = detect(_flight(0.25, seed=4, idle_vibration_m_s2=1.5)).intervals_s
    assert t0 == pytest.approx(3.0, abs=0.2) and t1 == pytest.approx(17.0, abs=0.2)


@pytest.mark.parametrize("hover", [0.10, 0.70])
def test_spooling_up_on_the_ground_is_not_flight(hover):
    # for a second before lift-off and after touch-down the command rises past half the hover
    # and the motors shake the IMU while the ground still carries the vehicle: the height,
    # still at the ground level, says it has not left
    (t0, t1), = detect(_flight(hover, seed=5, idle_vibration_m_s2=1.5, spool_s=1.0)).intervals_s
    assert t0 == pytest.approx(3.0, abs=0.1) and t1 == pytest.approx(17.0, abs=0.1)


def test_a_height_too_noisy_to_clear_the_ground_leaves_the_accelerometer_edges():
    # a GPS-grade height (0.5 m noise) on a 1 m flight never clears its band: it cannot place
    # the lift-off, so the accelerometer's edges stand (never a flight thrown away)
    a = detect(_flight(0.4, seed=6, climb_m=1.0, height_noise_m=0.5))
    (t0, t1), = a.intervals_s
    assert t0 == pytest.approx(3.0, abs=0.2) and t1 == pytest.approx(17.0, abs=0.2)
    assert "height leaves" not in a.detail


def test_landed_state_wins():
    log = _flight(0.4)
    log.meta["airborne_intervals_s"] = [[5.0, 12.0]]
    a = detect(log)
    assert a.source == "landed_state" and a.intervals_s == ((5.0, 12.0),)


def test_quiet_hover_is_not_the_ground():
    # starts in a steady hover (as quiet as a resting vehicle): a quiet stretch with the
    # thrust that holds the weight is a hover, so the vehicle never touched the ground
    # until it lands at 17 s
    a = detect(_flight(0.5, seed=2, start_in_air=True))
    (t0, t1), = a.intervals_s
    assert t0 == pytest.approx(0.0) and t1 == pytest.approx(17.0, abs=0.2)


def test_only_a_throttle_command_needs_the_model_hover():
    t = np.arange(0.0, 10.0, 0.01)
    u = np.where((t > 2) & (t < 8), 0.12, 0.02)  # a racing quad: hover 0.12, idle 0.02
    log = FlightLog({"thrust_ref_norm": Series(t, u)}, [], {"source": "throttle only"})
    with pytest.raises(MissingSignals, match="airborne"):
        detect(log)
    a = detect(log, hover_thrust_norm=0.12)
    assert a.source == "thrust_vs_hover"
    (t0, t1), = a.intervals_s
    assert t0 == pytest.approx(2.0, abs=0.02) and t1 == pytest.approx(8.0, abs=0.02)


def test_shipped_logs(shared_data):
    from ground.readers import read_log

    # RotorPy's Crazyflie (hover throttle ~0.51) starts and stays in the air: no landed state,
    # no ground contact -> airborne throughout
    for case in ("none", "ground_effect"):
        log = read_log(shared_data / "rotorpy" / f"cf_{case}_id.tlog")
        assert "airborne_intervals_s" not in log.meta
        a = detect(log)
        assert a.source == "no_ground_contact"
        assert a.intervals_s == (log.t_range_s,)
    # the real Crazyflie's own airborne column says 3.45..38.18 s (height > 0.2 m); from the
    # accelerometer alone, lift-off and touchdown lie just outside it
    log = read_log(shared_data / "real" / "crazyflie_vicon_star_fast.csv.gz")
    own = log.meta.pop("airborne_intervals_s")
    (t0, t1), = detect(log).intervals_s
    assert own[0][0] - 2.0 < t0 < own[0][0] and own[0][1] < t1 < own[0][1] + 2.0
    # the dataset's raw layout: the rotors spool up from 2.02 s with the command past half its
    # in-flight median; Vicon puts the lift-off at ~2.9 s (the height 1 mm up at 2.85 s, 7 mm
    # at 3.0 s) and the touch-down at ~23.0 s
    log = read_log(shared_data / "real" / "nanobench_raw" / "B3_figure8_fast_rep1.csv.gz")
    a = detect(log)
    (t0, t1), = a.intervals_s
    t_first = log.t_range_s[0]
    assert 2.8 < t0 - t_first < 3.05 and 22.9 < t1 - t_first < 23.3, a
    assert "height leaves the ground level" in a.detail


def _without_thrust(log):
    return FlightLog({k: v for k, v in log.series.items() if k != "thrust_ref_norm"}, log.segments,
                     {k: v for k, v in log.meta.items() if k != "airborne_intervals_s"})


def test_without_a_thrust_command_a_quiet_hover_or_low_pass_is_not_the_ground(shared_data):
    # nothing says the ground carries the weight: a simulator's IMU is as quiet in the air as
    # at rest, so quiet alone put 18-30 s of these 60 s flights on the ground (and a median-
    # height rule kept the low passes there); a rest must also stand still, at the ground
    from ground.readers import read_log

    for case in ("none", "ground_effect", "drag", "battery_sag"):
        log = _without_thrust(read_log(shared_data / "rotorpy" / f"cf_{case}_id.tlog"))
        a = detect(log)
        assert a.intervals_s == (log.t_range_s,), (case, a)
    # the real Crazyflie rests 1.7 cm apart before and after (pad, floor): both are the ground,
    # and the flight between is found as with its thrust command
    full = read_log(shared_data / "real" / "crazyflie_vicon_star_fast.csv.gz")
    full.meta.pop("airborne_intervals_s")
    (w0, w1), = detect(full).intervals_s
    (t0, t1), = detect(_without_thrust(full)).intervals_s
    assert t0 == pytest.approx(w0, abs=0.1) and t1 == pytest.approx(w1, abs=0.1)


def test_against_px4s_land_detector(shared_data):
    # PX4's own land detector (vehicle_land_detected) taken out of the log: the data put the
    # flight inside its airborne time, lifting off once the command nears the hover (PX4
    # reports the take-off as the throttle comes up), and find the touch-and-go at ~104 s
    # that the detector missed: command 0.15 (40 % of hover), |f| at g with vz ~ 0
    from ground.readers import read_log

    log = read_log(shared_data / "real" / "px4_aquaquad_2016-09-17_topics")
    (own_t0, own_t1), = log.meta.pop("airborne_intervals_s")
    a = detect(log)
    assert a.source == "at_rest"
    t0 = log.t_range_s[0]
    ivs = [(x - t0, y - t0) for x, y in a.intervals_s]
    own_t0, own_t1 = own_t0 - t0, own_t1 - t0
    assert own_t0 < ivs[0][0] < own_t0 + 1.5 and own_t1 - 1.0 < ivs[-1][1] <= own_t1 + 0.5
    assert any(b < 104.2 < c for (_, b), (c, _) in zip(ivs, ivs[1:]))  # on the ground at 104.2 s
    assert sum(y - x for x, y in ivs) > 0.95 * (own_t1 - own_t0)
