"""The frame helpers the ground readers added to models/frames.py, against known vectors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from models import frames


def test_world_vectors_known():
    v = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(frames.world_vec_to_ned_array(v, "ned"), [1, 2, 3])
    np.testing.assert_allclose(frames.world_vec_to_ned_array(v, "nwu"), [1, -2, -3])
    np.testing.assert_allclose(frames.world_vec_to_ned_array(v, "enu"), [2, 1, -3])
    np.testing.assert_allclose(frames.body_vec_to_frd_array(v, "flu"), [1, -2, -3])
    with pytest.raises(ValueError, match="world frame"):
        frames.world_vec_to_ned_array(v, "xyz")


def test_quat_mul_array_matches_scalar():
    rng = np.random.default_rng(1)
    q, r = rng.normal(size=(5, 4)), rng.normal(size=(5, 4))
    got = frames.quat_mul_array(q, r)
    for i in range(5):
        np.testing.assert_allclose(got[i], frames.quat_mul(tuple(q[i]), tuple(r[i])), atol=1e-12)


@pytest.mark.parametrize("world,body,scalar", [("nwu", "flu", frames.quat_nwu_flu_to_ned_frd),
                                                ("enu", "flu", frames.quat_enu_flu_to_ned_frd)])
def test_quat_conversion_matches_scalar_and_rotates_vectors(world, body, scalar):
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = frames.quat_normalize(tuple(rng.normal(size=4)))
        got = frames.quat_to_ned_frd_array(np.array(q), world, body)
        np.testing.assert_allclose(got, scalar(q), atol=1e-12)
        # a body vector rotated in the source frames equals the converted vector rotated in NED/FRD
        v_body_src = rng.normal(size=3)
        v_world_src = frames.quat_rotate(q, tuple(v_body_src))
        v_world_ned = frames.world_vec_to_ned_array(np.array(v_world_src), world)
        v_body_frd = frames.body_vec_to_frd_array(v_body_src, body)
        np.testing.assert_allclose(frames.quat_rotate(tuple(got), tuple(v_body_frd)), v_world_ned, atol=1e-12)


def test_euler_conversion_known():
    # ENU/FLU level, nose east -> NED yaw +90°; NWU: roll kept, pitch and yaw negated
    np.testing.assert_allclose(frames.euler_to_ned_frd_array(np.zeros(3), "enu", "flu"), [0, 0, math.pi / 2],
                               atol=1e-12)
    e = np.array([0.1, 0.2, 0.3])
    np.testing.assert_allclose(frames.euler_to_ned_frd_array(e, "nwu", "flu"), [0.1, -0.2, -0.3], atol=1e-12)
    # roll and pitch do not depend on the source yaw (readers rely on it for references)
    for yaw in (-2.0, 0.0, 1.0):
        out = frames.euler_to_ned_frd_array(np.array([0.1, 0.2, yaw]), "enu", "flu")
        np.testing.assert_allclose(out[:2], [0.1, -0.2], atol=1e-12)


def test_euler_rates_array_matches_scalar():
    e, w = (0.2, -0.3, 1.0), (0.5, -0.1, 0.7)
    np.testing.assert_allclose(frames.euler_rates_from_body_rates_array(np.array(e), np.array(w)),
                               frames.euler_rates_from_body_rates(e, w), atol=1e-12)
    assert frames.world_up_sign("ned") == 1.0 and frames.world_up_sign("enu") == -1.0
