"""ULog reader (pyulog) on the real PX4 CubeOrange log."""

from __future__ import annotations

import numpy as np
import pytest

from ground.readers import detect_format, read_log
from models import frames


def test_px4_cubeorange_ulog(shared_data):
    p = shared_data / "real" / "px4_cubeorange_small.ulg"
    assert detect_format(p) == "ulog"
    log = read_log(p)
    assert log.meta["reader"] == "ulog" and log.meta["vehicle"]["ver_hw"] == "CUBEPILOT_CUBEORANGE"
    assert log.meta["missing"] == []
    assert log.meta["found"]["p_rad_s"] == "vehicle_angular_velocity.xyz[0]"
    assert not log.has("x_ned_m")  # xy estimate never valid in this log: not made up
    assert [(s.mode, s.armed) for s in log.segments] == [("MANUAL", True), ("MANUAL", False)]
    assert log.segments[0].t_end_s == pytest.approx(25.83, abs=0.01)
    (a, b), = log.meta["airborne_intervals_s"]
    assert 22.0 < a < b < 24.5
    # attitude and accelerometer agree on NED/FRD: specific force rotated to NED ≈ (0, 0, -g)
    f = log.series["fz_frd_m_s2"]
    fb = np.stack([np.interp(f.t_s, log.series[n].t_s, log.series[n].v)
                   for n in ("fx_frd_m_s2", "fy_frd_m_s2", "fz_frd_m_s2")], -1)
    e = np.stack([np.interp(f.t_s, log.series[n].t_s, np.unwrap(log.series[n].v))
                  for n in ("roll_rad", "pitch_rad", "yaw_rad")], -1)
    f_ned = np.einsum("nij,nj->ni", frames.rot_from_euler_array(e), fb)
    still = f.t_s < 22.0
    np.testing.assert_allclose(np.median(f_ned[still], axis=0), [0.0, 0.0, -9.8], atol=0.3)
    # the thrust command is positive (PX4 logs it as -thrust_body[2])
    assert log.series["thrust_ref_norm"].v.max() > 0.2
    assert log.series["z_ned_m"].v.min() < -1.0  # climbed about a metre: up is negative down


def test_topic_variants_old_and_new_px4():
    from ground.readers.ulog_reader import from_topics

    n = 50
    ts = (np.arange(n) * 10_000 + 1_000_000).astype(np.uint64)
    q = np.array(frames.quat_from_euler(0.1, -0.2, 2.5))
    q_d = np.array(frames.quat_from_euler(0.15, -0.25, 0.0))
    att = {"timestamp": ts, **{f"q[{i}]": np.full(n, q[i], np.float32) for i in range(4)},
           "rollspeed": np.full(n, 0.3, np.float32), "pitchspeed": np.zeros(n, np.float32),
           "yawspeed": np.full(n, -0.1, np.float32)}  # 2016-style: rates inside vehicle_attitude
    new_sp = {"timestamp": ts, **{f"q_d[{i}]": np.full(n, q_d[i], np.float32) for i in range(4)},
              "thrust_body[0]": np.zeros(n), "thrust_body[1]": np.zeros(n), "thrust_body[2]": np.full(n, -0.4),
              "yaw_sp_move_rate": np.full(n, 0.2)}
    status = {"timestamp": ts[[0, 30]], "nav_state": np.array([15, 1]), "arming_state": np.array([2, 2])}
    log = from_topics({"vehicle_attitude": att, "vehicle_attitude_setpoint": new_sp, "vehicle_status": status},
                      float(ts[-1]) * 1e-6, {"source": "synthetic"})
    np.testing.assert_allclose(log.series["roll_ref_rad"].v, 0.15, atol=1e-6)
    np.testing.assert_allclose(log.series["pitch_ref_rad"].v, -0.25, atol=1e-6)
    np.testing.assert_allclose(log.series["yaw_rad"].v, 2.5, atol=1e-6)
    np.testing.assert_allclose(log.series["thrust_ref_norm"].v, 0.4)
    np.testing.assert_allclose(log.series["p_rad_s"].v, 0.3, atol=1e-7)
    assert log.meta["found"]["p_rad_s"] == "vehicle_attitude.rollspeed"
    assert [(s.mode, s.armed) for s in log.segments] == [("STAB", True), ("ALTCTL", True)]
    assert log.segments[1].t_start_s == pytest.approx(1.3)
    assert "fz_frd_m_s2" not in log.series and "x_ned_m" not in log.meta["found"]
