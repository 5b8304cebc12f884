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
