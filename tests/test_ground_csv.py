"""CSV + YAML column map reader: the shipped maps on the real files, and frames/units."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ground.airborne import detect
from ground.flightlog import MissingSignals
from ground.readers import read_log
from ground.readers.csvmap import load_column_map, shipped_maps
from models import frames
from models.schema import SchemaError


def test_px4_s250aq(shared_data):
    log = read_log(shared_data / "real" / "px4_s250aq_2016-12-13.csv.gz")
    assert log.meta["reader"] == "csv" and "px4_s250aq_csv" in log.meta["column_map"]
    log.require(["roll_ref_rad", "pitch_ref_rad", "yaw_rate_ref_rad_s", "thrust_ref_norm",
                 "roll_rad", "pitch_rad", "yaw_rate_rad_s", "z_ned_m", "fz_frd_m_s2"], "test")
    assert not log.has("x_ned_m") and not log.has("vx_ned_m_s")  # no GPS in that flight
    assert log.t_range_s[1] == pytest.approx(309.3, abs=0.1)
    manual = [s for s in log.segments if s.mode == "MANUAL"]
    assert manual[0].t_start_s == pytest.approx(0.0) and manual[0].t_end_s == pytest.approx(278.8, abs=0.1)
    assert all(s.armed for s in log.segments)
    # no landing detector in the file: airborne time comes from the data (the accelerometer
    # at rest on the ground, then the height). The throttle leaves idle at 4.1 s and passes
    # half the hover (~0.37) at 4.6 s, but the ground carries the vehicle (|f| = g, the
    # barometer at its ground level) until |f| rises past g at ~6.2 s and the barometer
    # climbs; it is back at rest within a second of the throttle's return at 307.7 s
    assert "airborne_intervals_s" not in log.meta
    air_found = detect(log)
    assert air_found.source == "at_rest"
    (a, b), = air_found.intervals_s
    assert 5.9 < a < 6.6 and 307.0 < b < 308.7
    # hover: FRD accelerometer reads about -g on z
    fz = log.series["fz_frd_m_s2"]
    air = (fz.t_s > 10) & (fz.t_s < 270)
    assert np.median(fz.v[air]) == pytest.approx(-9.8, abs=0.4)
    # roll follows its reference (a sign error would make this negative)
    r, rr = log.series["roll_rad"], log.series["roll_ref_rad"]
    fly = (r.t_s > 10) & (r.t_s < 270)
    assert np.corrcoef(np.interp(r.t_s, rr.t_s, rr.v)[fly], r.v[fly])[0, 1] > 0.8


@pytest.mark.parametrize("name", ["crazyflie_vicon_star_fast.csv.gz", "crazyflie_vicon_star_medium.csv.gz"])
def test_crazyflie_vicon_converted_to_ned_frd(shared_data, name):
    log = read_log(shared_data / "real" / name)
    assert "crazyflie_vicon_csv" in log.meta["column_map"]
    assert "yaw_rate_ref_rad_s" in log.meta["missing"] and not log.has("yaw_rate_ref_rad_s")
    z = log.series["z_ned_m"].v
    assert np.min(z) < -0.3  # flying above the floor is negative down
    fz = log.series["fz_frd_m_s2"].v
    assert np.median(fz) == pytest.approx(-9.8, abs=0.4)
    # NED physics: north acceleration ≈ -g tanθ (nose down = accelerate forward), east ≈ g tanφ
    t = log.series["vx_ned_m_s"].t_s
    ax = np.gradient(log.series["vx_ned_m_s"].v, t)
    ay = np.gradient(log.series["vy_ned_m_s"].v, t)
    pitch, roll = log.series["pitch_rad"].v, log.series["roll_rad"].v
    yaw = log.series["yaw_rad"].v
    assert np.max(np.abs(yaw)) < 0.3  # flown at near-constant heading: body ≈ world axes
    assert np.corrcoef(ax, -9.81 * np.tan(pitch))[0, 1] > 0.5
    assert np.corrcoef(ay, 9.81 * np.tan(roll))[0, 1] > 0.5
    # pitch reference (sign-flipped by the dataset to the Vicon convention) follows pitch
    pr = log.series["pitch_ref_rad"].v
    assert np.corrcoef(pr, pitch)[0, 1] > 0.5
    assert log.meta["airborne_intervals_s"]


def _write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _map(**over):
    doc = {"kind": "csv_column_map", "schema_version": 1, "time": {"column": "t", "unit": "ms"},
           "frame": {"world": "enu", "body": "flu"},
           "columns": {"e": {"signal": "x_ned_m", "unit": "mm"}, "n": {"signal": "y_ned_m", "unit": "mm"},
                       "u": {"signal": "z_ned_m", "unit": "mm"},
                       "r": {"signal": "roll_rad", "unit": "deg"}, "p": {"signal": "pitch_rad", "unit": "deg"},
                       "y": {"signal": "yaw_rad", "unit": "deg"},
                       "gz": {"signal": "r_rad_s", "unit": "deg/s"},
                       "thr": {"signal": "thrust_ref_norm", "unit": "percent"}}}
    doc.update(over)
    return doc


def test_known_rotation_enu_flu_reads_back_in_ned_frd(tmp_path):
    # body yawed 30° left of east (ENU yaw +30°), pitched 10° nose up, rolled 5° right wing down
    roll_flu, pitch_flu, yaw_enu = 5.0, -10.0, 30.0  # FLU pitch is positive nose down
    text = "t,e,n,u,r,p,y,gz,thr\n" + "".join(
        f"{k * 10},1000,2000,3000,{roll_flu},{pitch_flu},{yaw_enu},10,{50 + k}\n" for k in range(5))
    log = read_log(_write(tmp_path, text), _map())
    np.testing.assert_allclose(log.series["t_s" if False else "x_ned_m"].t_s, [0, 0.01, 0.02, 0.03, 0.04])
    assert log.series["x_ned_m"].v[0] == pytest.approx(2.0)  # north = ENU y
    assert log.series["y_ned_m"].v[0] == pytest.approx(1.0)  # east = ENU x
    assert log.series["z_ned_m"].v[0] == pytest.approx(-3.0)
    assert math.degrees(log.series["roll_rad"].v[0]) == pytest.approx(5.0)
    assert math.degrees(log.series["pitch_rad"].v[0]) == pytest.approx(10.0)
    assert math.degrees(log.series["yaw_rad"].v[0]) == pytest.approx(60.0)  # 90° - 30°: east of north
    assert math.degrees(log.series["r_rad_s"].v[0]) == pytest.approx(-10.0)
    assert log.series["thrust_ref_norm"].v[-1] == pytest.approx(0.54)
    # the converted attitude maps the body nose where the source attitude does
    q_src = frames.quat_from_euler(*np.radians([roll_flu, pitch_flu, yaw_enu]))
    nose_ned = frames.world_vec_to_ned_array(np.array(frames.quat_rotate(q_src, (1.0, 0.0, 0.0))), "enu")
    e = [log.series[n].v[0] for n in ("roll_rad", "pitch_rad", "yaw_rad")]
    np.testing.assert_allclose(frames.quat_rotate(frames.quat_from_euler(*e), (1.0, 0.0, 0.0)), nose_ned, atol=1e-9)


def test_empty_cells_and_missing_report(tmp_path):
    text = "t,e,n,u,r,p,y,gz,thr\n0,1,1,1,,,,,\n10,2,2,2,,,,,\n"
    log = read_log(_write(tmp_path, text), _map())
    assert not log.has("roll_rad") and "roll_rad" in log.meta["missing"]
    with pytest.raises(MissingSignals, match="roll_rad"):
        log.require(["roll_rad"], "roll identification")


def test_bad_maps_rejected(tmp_path):
    p = _write(tmp_path, "t,e\n0,1\n")
    bad_unit = _map(columns={"e": {"signal": "x_ned_m", "unit": "rad"}})
    with pytest.raises(SchemaError, match="columns.e.unit"):
        read_log(p, bad_unit)
    with pytest.raises(SchemaError, match="bogus"):
        read_log(p, _map(bogus=1))
    with pytest.raises(SchemaError, match="column map"):
        read_log(p)  # no shipped map matches this header
    assert {"px4_s250aq_csv", "crazyflie_vicon_csv"} <= set(shipped_maps())
    assert load_column_map("px4_s250aq_csv").world == "ned"


def test_gzip_and_tsv(tmp_path):
    import gzip

    p = tmp_path / "log.tsv.gz"
    p.write_bytes(gzip.compress(b"t\te\tn\tu\n0\t1\t2\t3\n10\t1\t2\t3\n"))
    log = read_log(p, _map())
    assert log.series["z_ned_m"].v[0] == pytest.approx(-0.003)
    assert "roll_rad" in log.meta["missing"] and "r" in log.meta["absent_columns"]
