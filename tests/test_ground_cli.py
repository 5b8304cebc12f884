"""inspect / convert / mocap command lines, run through the mavquad entry point."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ground.cli import main
from ground.readers import read_log
from ground.tlog_synth import write_synthetic_tlog


@pytest.fixture(scope="module")
def tlog(tmp_path_factory):
    p = tmp_path_factory.mktemp("cli") / "flight.tlog"
    write_synthetic_tlog(p, 6.0)
    return p


def test_inspect_tlog_json(tlog, capsys):
    assert main(["inspect", str(tlog), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["format"] == "tlog" and info["messages"]["ATTITUDE"]["rate_hz"] == pytest.approx(100.0, rel=0.02)
    f = info["flight"]
    assert f["missing"] == [] and f["signals"]["roll_rad"]["from"] == "ATTITUDE.roll"
    assert f["segments"][0]["mode"] == "STABILIZE" and f["duration_s"] == pytest.approx(6.0)


def test_inspect_text_and_real_files(shared_data, capsys):
    assert main(["inspect", str(shared_data / "real" / "px4_cubeorange_small.ulg")]) == 0
    out = capsys.readouterr().out
    assert "vehicle_attitude" in out and "MANUAL" in out and "signals found" in out
    assert main(["inspect", str(shared_data / "real" / "crazyflie_vicon_star_fast.csv.gz"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["flight"]["missing"] == ["yaw_rate_ref_rad_s"] and info["rows"] > 4000


def test_inspect_dataflash(tmp_path, capsys):
    from test_ground_dataflash import _write_bin

    p = tmp_path / "f.bin"
    _write_bin(p)
    assert main(["inspect", str(p), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["messages"]["IMU"]["count"] == 400 and info["messages"]["ATT"]["rate_hz"] == pytest.approx(100.0)
    assert [g["mode"] for g in info["flight"]["segments"]][:3] == ["STABILIZE", "STABILIZE", "ALT_HOLD"]


def test_inspect_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "x.dat"
    bad.write_bytes(b"\x00\x01\x02 not a log")
    assert main(["inspect", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "not a log format" in err and len(err.strip().splitlines()) == 1


def test_convert_round_trip_and_resample(tlog, tmp_path):
    out = tmp_path / "flight.csv"
    assert main(["convert", str(tlog), "--to", "csv", "--out", str(out)]) == 0
    a, b = read_log(tlog), read_log(out)
    assert set(a.series) == set(b.series)
    for n in a.series:
        np.testing.assert_allclose(b.series[n].t_s, a.series[n].t_s, atol=1e-6)
        np.testing.assert_allclose(b.series[n].v, a.series[n].v, rtol=1e-8, atol=1e-9)
    assert [(s.mode, s.armed) for s in b.segments] == [(s.mode, s.armed) for s in a.segments]
    assert b.meta["airborne_intervals_s"][0][0] == pytest.approx(a.meta["airborne_intervals_s"][0][0], abs=0.011)
    assert main(["convert", str(tlog), "--out", str(out)]) == 1  # exists, no --force
    uni = tmp_path / "uniform.csv"
    assert main(["convert", str(tlog), "--out", str(uni), "--rate", "25"]) == 0
    u = read_log(uni)
    np.testing.assert_allclose(np.diff(u.series["roll_rad"].t_s), 0.04, atol=1e-9)
    npz = tmp_path / "flight.npz"
    assert main(["convert", str(tlog), "--to", "npz", "--out", str(npz)]) == 0
    assert set(read_log(npz).series) == set(a.series)


def test_mocap_cli(tmp_path, capsys):
    from models import frames

    (tmp_path / "layout.yaml").write_text(
        "kind: mocap_layout\nschema_version: 1\nbody_frame: frd\nunit: m\n"
        "markers: {a: [0.3, 0, 0], b: [0, 0.3, 0], c: [-0.3, 0, -0.05], d: [0, -0.25, -0.1]}\n"
        "tracks: {world: enu, unit: mm}\n")
    body = np.array([[0.3, 0, 0], [0, 0.3, 0], [-0.3, 0, -0.05], [0, -0.25, -0.1]])
    rows = ["t,a_x,a_y,a_z,b_x,b_y,b_z,c_x,c_y,c_z,d_x,d_y,d_z"]
    rng = np.random.default_rng(0)
    for k in range(200):
        t = 0.01 * k
        pos = np.array([np.sin(t), 0.5 * t, -1.0])
        R = np.array(frames.rot_from_euler(0.1 * np.sin(3 * t), 0.05, 0.2 * t))
        w = frames.enu_to_ned_array((R @ body.T).T + pos) * 1000 + rng.normal(0, 0.5, (4, 3))
        cells = [f"{x:.3f}" for x in w.ravel()]
        if k % 7 == 0:
            cells[0:3] = ["NaN"] * 3
        rows.append(f"{t}," + ",".join(cells))
    (tmp_path / "m.csv").write_text("\n".join(rows) + "\n")
    out = tmp_path / "poses.csv"
    assert main(["mocap", str(tmp_path / "m.csv"), "--layout", str(tmp_path / "layout.yaml"), "--out", str(out),
                 "--smooth", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["poses"] == 200 and info["markers_visible"] == {"3": 29, "4": 171}
    assert info["residual_mm"]["median"] < 1.0
    log = read_log(out)
    assert log.has("vx_ned_m_s", "ax_ned_m_s2", "yaw_rad")
    t = log.series["vy_ned_m_s"].t_s
    inner = (t > 0.3) & (t < 1.7)
    np.testing.assert_allclose(log.series["vy_ned_m_s"].v[inner], 0.5, atol=0.05)
    np.testing.assert_allclose(log.series["yaw_rad"].v, 0.2 * log.series["yaw_rad"].t_s, atol=0.01)
