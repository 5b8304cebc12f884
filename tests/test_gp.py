"""Exact and sparse GP: gradients, posterior against a dense computation, sparse = exact at
M = N, fitting a known function, fast path, YAML round trip, strict loading."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from models import gp_kernel as gk
from models.gp import ExactGP, SparseGP, gp_from_dict
from models.gp_sparse import kmeanspp
from models.schema import SchemaError


def known_data(n: int, seed: int = 0, noise: float = 0.05):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-2.0, 2.0, (n, 3))
    f = np.sin(1.5 * x[:, 0]) + 0.3 * x[:, 1] ** 2 - 0.2 * x[:, 2]
    return x, f + noise * rng.normal(size=n), f


THETA = np.log([0.7, 0.3, 0.05, 0.01, 1.2])     # [w1, w2, w3, v0, v1]


def fd_grad(fun, theta, eps=1e-6):
    return np.array([(fun(theta + eps * e)[0] - fun(theta - eps * e)[0]) / (2 * eps)
                     for e in np.eye(theta.size)])


def dense_reference(x, y, xt, theta):
    """Textbook GP on standardised data, straight from the formulas with (N, N, D) arrays."""
    xm, xsd, ym, ysd = x.mean(0), x.std(0), y.mean(), y.std()
    a, b, yy = (x - xm) / xsd, (xt - xm) / xsd, (y - ym) / ysd
    w, v0, v1 = np.exp(theta[:-2]), math.exp(theta[-2]), math.exp(theta[-1])
    kern = lambda p, q: v1 * np.exp(-0.5 * (((p[:, None, :] - q[None, :, :]) ** 2) * w).sum(-1))
    k = kern(a, a) + v0 * np.eye(len(a))
    ks = kern(b, a)
    mean = ym + ysd * ks @ np.linalg.solve(k, yy)
    var = ysd ** 2 * (v1 - np.einsum("ij,ji->i", ks, np.linalg.solve(k, ks.T)) + v0)
    lml = -0.5 * yy @ np.linalg.solve(k, yy) - 0.5 * np.linalg.slogdet(k)[1] - 0.5 * len(a) * math.log(2 * math.pi)
    return mean, var, lml


@pytest.mark.parametrize("theta", [THETA, np.log([0.4, 0.02, 1.7])], ids=["ard", "isotropic"])
def test_exact_gradient_matches_finite_differences(theta):
    x, y, _ = known_data(80)
    gp = ExactGP(ard=theta.size == 5).fit(x, y, theta=theta)
    value, grad = gp.log_marginal_likelihood(theta)
    np.testing.assert_allclose(grad, fd_grad(gp.log_marginal_likelihood, theta), rtol=1e-6, atol=1e-6)
    assert np.isfinite(value)


def test_posterior_matches_dense_computation():
    x, y, _ = known_data(70)
    xt = np.random.default_rng(5).uniform(-2.5, 2.5, (25, 3))
    gp = ExactGP().fit(x, y, theta=THETA)
    mean, var = gp.predict(xt, return_var=True)
    ref_mean, ref_var, ref_lml = dense_reference(x, y, xt, THETA)
    np.testing.assert_allclose(mean, ref_mean, rtol=0, atol=1e-8)
    np.testing.assert_allclose(var, ref_var, rtol=0, atol=1e-8)
    assert gp.log_marginal_likelihood(THETA)[0] == pytest.approx(ref_lml, abs=1e-8)


def test_fit_recovers_known_function_and_noise():
    x, y, _ = known_data(300, noise=0.05)
    xt, _, ft = known_data(200, seed=9)
    gp = ExactGP().fit(x, y, rng=np.random.default_rng(1))
    rmse = float(np.sqrt(np.mean((gp.predict(xt) - ft) ** 2)))
    assert rmse < 0.03          # well below the 0.05 noise: the function, not the noise
    noise_var = gp.hyper.v0 * gp.scaler.y_scale ** 2
    assert 0.5 * 0.05 ** 2 < noise_var < 2.0 * 0.05 ** 2
    # the irrelevant-ish third input (linear, small) gets a longer length scale than the first
    assert gp.hyper.w[0] > gp.hyper.w[2]
    # the optimum is a stationary point of the objective (inside the bounds)
    _, g = gp.log_marginal_likelihood(gp.theta)
    assert np.max(np.abs(g)) < 1e-2 * 300


def test_hyper_subset_fit_is_close_to_full_fit():
    x, y, _ = known_data(600, noise=0.05)
    xt, _, ft = known_data(200, seed=9)
    full = ExactGP().fit(x, y)
    sub = ExactGP().fit(x, y, hyper_subset=200)
    r_full = np.sqrt(np.mean((full.predict(xt) - ft) ** 2))
    r_sub = np.sqrt(np.mean((sub.predict(xt) - ft) ** 2))
    assert r_sub < 1.3 * r_full
    assert sub.inputs.shape[0] == 600          # the posterior uses every point


def test_fast_path_and_gradient_match_batch_predict():
    x, y, _ = known_data(120)
    gp = ExactGP().fit(x, y, theta=THETA)
    pts = np.vstack([np.random.default_rng(3).uniform(-3, 3, (20, 3)), [[60.0, -80.0, 90.0]]])
    batch = gp.predict(pts)
    fast = np.array([gp.predict_mean_one(p) for p in pts])
    np.testing.assert_allclose(fast, batch, rtol=1e-12, atol=1e-12)
    p = pts[0]
    mean, grad = gp.predict_mean_grad_one(p)
    assert mean == pytest.approx(batch[0], abs=1e-12)
    fd = np.array([(gp.predict(p + 1e-6 * e)[0] - gp.predict(p - 1e-6 * e)[0]) / 2e-6 for e in np.eye(3)])
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-7)


def yaml_trip(d):
    return yaml.safe_load(yaml.safe_dump(d, sort_keys=False))


@pytest.mark.parametrize("make", [lambda: ExactGP(), lambda: ExactGP(ard=False),
                                  lambda: SparseGP(30, "fitc"), lambda: SparseGP(30, "vfe")],
                         ids=["exact", "exact-iso", "fitc", "vfe"])
def test_yaml_round_trip_predicts_bit_identically(make):
    x, y, _ = known_data(150)
    gp = make().fit(x, y, rng=np.random.default_rng(2), restarts=2)
    loaded = gp_from_dict(yaml_trip(gp.to_dict()), "model.yaml", "gp")
    assert type(loaded) is type(gp)
    xt = np.random.default_rng(4).uniform(-2, 2, (40, 3))
    m0, v0 = gp.predict(xt, return_var=True)
    m1, v1 = loaded.predict(xt, return_var=True)
    assert np.array_equal(m0, m1) and np.array_equal(v0, v1)
    assert all(gp.predict_mean_one(p) == loaded.predict_mean_one(p) for p in xt)
    assert loaded.to_dict() == gp.to_dict()


def test_from_dict_errors_name_the_key():
    x, y, _ = known_data(30)
    d = ExactGP().fit(x, y, theta=THETA).to_dict()
    cases = [
        ({k: v for k, v in d.items() if k != "alpha"}, "'gp.alpha'"),
        ({**d, "alpha": d["alpha"][:-1]}, "'gp.alpha'"),
        ({**d, "log_w": [0.0, 0.0]}, "'gp.log_w'"),
        ({**d, "x_scale": [1.0, -1.0, 1.0]}, "'gp.x_scale[1]'"),
        ({**d, "inputs": d["inputs"][:3] + [[1.0, "a", 2.0]] + d["inputs"][4:]}, "'gp.inputs[3]'"),
        ({**d, "extra": 1}, "'gp.extra'"),
        ({**d, "type": "magic"}, "'gp.type'"),
    ]
    for bad, key in cases:
        with pytest.raises(SchemaError, match=key.replace("[", r"\[").replace("]", r"\]")):
            gp_from_dict(bad, "m.yaml", "gp")
    sd = SparseGP(10).fit(x, y, theta=THETA).to_dict()
    with pytest.raises(SchemaError, match=r"'b_matrix\[2\]'"):
        SparseGP.from_dict({**sd, "b_matrix": sd["b_matrix"][:2] + [[0.0]] + sd["b_matrix"][3:]})


@pytest.mark.parametrize("method", ["fitc", "vfe"])
def test_sparse_with_all_points_equals_exact(method):
    x, y, _ = known_data(60)
    xt = np.random.default_rng(6).uniform(-2.5, 2.5, (30, 3))
    ex = ExactGP().fit(x, y, theta=THETA)
    sp = SparseGP(n_inducing=60, method=method).fit(x, y, theta=THETA)
    assert np.array_equal(sp.inputs, x)
    m_e, v_e = ex.predict(xt, return_var=True)
    m_s, v_s = sp.predict(xt, return_var=True)
    np.testing.assert_allclose(m_s, m_e, rtol=0, atol=1e-8)
    np.testing.assert_allclose(v_s, v_e, rtol=0, atol=1e-8)
    le, ge = ex.log_marginal_likelihood(THETA)
    ls, gs = sp.log_marginal_likelihood(THETA)
    assert ls == pytest.approx(le, abs=1e-7)
    np.testing.assert_allclose(gs, ge, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("method", ["fitc", "vfe"])
@pytest.mark.parametrize("ard", [True, False])
def test_sparse_gradient_matches_finite_differences(method, ard):
    x, y, _ = known_data(120)
    theta = THETA if ard else np.log([0.4, 0.02, 1.7])
    sp = SparseGP(n_inducing=15, method=method, ard=ard).fit(x, y, theta=theta)
    _, g = sp.log_marginal_likelihood(theta)
    np.testing.assert_allclose(g, fd_grad(sp.log_marginal_likelihood, theta), rtol=1e-5, atol=1e-5)


def test_vfe_bound_is_below_exact_likelihood():
    x, y, _ = known_data(100)
    le, _ = ExactGP().fit(x, y, theta=THETA).log_marginal_likelihood(THETA)
    lv, _ = SparseGP(12, "vfe").fit(x, y, theta=THETA).log_marginal_likelihood(THETA)
    assert lv < le


@pytest.mark.parametrize("method", ["fitc", "vfe"])
def test_sparse_fit_on_many_points_tracks_the_function(method):
    x, y, _ = known_data(4000, noise=0.05)
    xt, _, ft = known_data(300, seed=9)
    sp = SparseGP(n_inducing=100, method=method).fit(x, y, hyper_subset=400)
    rmse = float(np.sqrt(np.mean((sp.predict(xt) - ft) ** 2)))
    assert rmse < 0.03
    _, var = sp.predict(xt, return_var=True)
    assert np.all(var > 0.5 * 0.05 ** 2)         # never below the noise it learnt
    refined = SparseGP(n_inducing=100, method=method).fit(
        x, y, hyper="sparse", hyper_subset=400, max_iter=30)
    assert refined.log_marginal_likelihood(refined.theta)[0] >= sp.log_marginal_likelihood(sp.theta)[0] - 1e-6


def test_kmeanspp_covers_the_clusters():
    rng = np.random.default_rng(0)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    z = np.vstack([c + 0.1 * rng.normal(size=(200, 2)) for c in centres])
    found = kmeanspp(z, 4, rng)
    d = np.sqrt(((found[:, None, :] - centres[None]) ** 2).sum(-1))
    assert sorted(np.argmin(d, axis=1).tolist()) == [0, 1, 2, 3]
    assert np.max(np.min(d, axis=0)) < 0.1


def test_cholesky_jitter_factors_a_singular_matrix():
    k = np.ones((4, 4))                       # rank 1: plain Cholesky fails
    chol = gk.cholesky_jitter(k)
    np.testing.assert_allclose(chol @ chol.T, k, atol=1e-6)


def test_duplicate_inputs_and_bad_calls():
    x, y, _ = known_data(40)
    xd, yd = np.vstack([x, x]), np.concatenate([y, y])       # exact duplicates: K near singular
    gp = ExactGP().fit(xd, yd, theta=np.log([0.7, 0.3, 0.05, 1e-8, 1.2]))
    assert np.all(np.isfinite(gp.predict(x)))
    with pytest.raises(RuntimeError):
        ExactGP().predict(x)
    with pytest.raises(ValueError):
        ExactGP().fit(x, y[:-1])
    with pytest.raises(ValueError):
        gp.predict(np.zeros((3, 2)))
    with pytest.raises(ValueError):
        SparseGP(10, method="dtc")
