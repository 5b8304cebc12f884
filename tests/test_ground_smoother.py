"""KF + RTS smoother against finite differences and Savitzky–Golay on known trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from ground.flightlog import FlightLog
from ground.smoother import (NoiseModel, _axis, compare_on_synthetic, forward_log_likelihood, smooth_log,
                             smooth_positions, synthetic_trajectory)


@pytest.mark.parametrize("seed", [0, 1])
def test_positions_only_beats_finite_differences_2x(seed):
    r = compare_on_synthetic(np.random.default_rng(seed), position_sd_m=1e-3)
    v, a = r["vel_rmse_m_s"], r["acc_rmse_m_s2"]
    assert v["kf_rts"] * 2 <= v["finite_diff"] and a["kf_rts"] * 2 <= a["finite_diff"]
    assert a["kf_rts"] < a["savgol"]  # the fixed-window SG baseline
    assert r["pos_rmse_m"]["kf_rts"] < r["pos_rmse_m"]["raw"]


def test_accelerometer_fusion_improves_further():
    rng_seed = 3
    pos_only = compare_on_synthetic(np.random.default_rng(rng_seed))
    fused = compare_on_synthetic(np.random.default_rng(rng_seed), accel_sd_m_s2=0.2)
    assert fused["acc_rmse_m_s2"]["kf_rts"] < 0.5 * pos_only["acc_rmse_m_s2"]["kf_rts"]
    assert fused["vel_rmse_m_s"]["kf_rts"] < pos_only["vel_rmse_m_s"]["kf_rts"]


def test_vectorised_likelihood_matches_filterpy():
    rng = np.random.default_rng(5)
    t, p, _, a = synthetic_trajectory(rng, duration_s=3.0)
    z = p[:, 0] + rng.normal(0, 1e-3, t.size)
    z[50:60] = np.nan  # occlusion
    acc = a[:, 0] + rng.normal(0, 0.2, t.size)
    for order in (3, 4):
        noise = NoiseModel(accel_sd_m_s2=0.2, order=order)
        for psd in (10.0, 1e4):
            ll_vec = forward_log_likelihood(t, z, acc, noise, np.array([psd]))[0]
            ll_fp = _axis(t, z, acc, noise, psd, smooth=False)[2]
            assert ll_vec == pytest.approx(ll_fp, rel=1e-9)


def test_gaps_uneven_sampling_and_flightlog_front_end():
    rng = np.random.default_rng(7)
    t, p, v, _ = synthetic_trajectory(rng, duration_s=6.0)
    keep = rng.random(t.size) > 0.2  # uneven sampling
    t, p, v = t[keep], p[keep], v[keep]
    z = p + rng.normal(0, 1e-3, p.shape)
    z[100:130] = np.nan  # occluded for a while
    r = smooth_positions(t, z)
    seen = np.ones(t.size, bool)
    seen[:50], seen[-50:], seen[90:140] = False, False, False  # ends and around the occlusion
    assert np.sqrt(np.mean((r.vel_ned_m_s[seen] - v[seen]) ** 2)) < 0.03
    assert np.all(r.sd[100:130, :, 0] > r.sd[:50, :, 0].mean())  # less sure where nothing was seen
    ok = np.isfinite(z[:, 0])
    log = FlightLog.from_columns(t[ok], {"x_ned_m": z[ok, 0], "y_ned_m": z[ok, 1], "z_ned_m": z[ok, 2]})
    out = smooth_log(log)
    assert out.has("vx_ned_m_s", "az_ned_m_s2") and "white snap" in out.meta["smoother"]["noise_model"]
