"""NARX regressors, one-step fit, free-run simulation of known systems, variance
propagation, the emulator's predict_next, and the dictionary round trip."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from models.gp import ExactGP, SparseGP
from models.narx import NarxModel, regressors
from models.schema import SchemaError


def steps(n: int, rng: np.random.Generator, lo: float = -1.0, hi: float = 1.0) -> np.ndarray:
    """Random levels held 5..30 samples: a smoothed random input with every frequency."""
    levels = rng.uniform(lo, hi, n // 5 + 1)
    return np.repeat(levels, rng.integers(5, 31, levels.size))[:n]


def linear_system(u: np.ndarray) -> np.ndarray:
    """y(t) = 1.5 y(t-1) - 0.7 y(t-2) + 0.5 u(t-1) + 0.1 u(t-2): poles 0.75 +- 0.37i."""
    y = np.zeros(len(u))
    for t in range(2, len(u)):
        y[t] = 1.5 * y[t - 1] - 0.7 * y[t - 2] + 0.5 * u[t - 1] + 0.1 * u[t - 2]
    return y


def nonlinear_system(u: np.ndarray) -> np.ndarray:
    """Saturating input and an output-dependent damping (a Wiener/Hammerstein-like mix)."""
    y = np.zeros(len(u))
    for t in range(2, len(u)):
        y[t] = (0.6 * y[t - 1] - 0.1 * y[t - 2] - 0.1 * y[t - 1] * abs(y[t - 1])
                + 0.8 * np.tanh(2.0 * u[t - 1]))
    return y


def test_regressor_layout_single_and_multi_input():
    y = np.arange(10.0)
    u = 100.0 + np.arange(10.0)
    x, t = regressors(u, y, lags=2)
    assert x.shape == (8, 4)
    np.testing.assert_array_equal(x[0], [1.0, 0.0, 101.0, 100.0])     # t = 2
    np.testing.assert_array_equal(t, y[2:])
    um = np.column_stack([u, -u])
    x, t = regressors(um, y, lags=3, delay=1)
    assert x.shape == (6, 9)
    # t = 4: y(3), y(2), y(1), then u(t-1-d) = u(2), u(1), u(0), each as [u1, u2]
    np.testing.assert_array_equal(x[0], [3, 2, 1, 102, -102, 101, -101, 100, -100])
    assert t[0] == 4.0
    with pytest.raises(ValueError):
        regressors(u[:-1], y)
    with pytest.raises(ValueError):
        regressors(u[:2], y[:2])


@pytest.mark.parametrize("system, bound", [(linear_system, 0.02), (nonlinear_system, 0.02)],
                         ids=["linear", "nonlinear"])
def test_free_run_reproduces_known_system(system, bound):
    """Fit one-step on a noisy identification record (noise 0.01), free-run a different
    input from two known samples: the simulated output stays within `bound` RMSE of the
    noise-free truth (the systems swing by about +-1 to +-3)."""
    rng = np.random.default_rng(0)
    u_id = steps(500, rng)
    y_id = system(u_id) + 0.01 * rng.normal(size=500)
    u_va = steps(400, np.random.default_rng(7), -0.9, 0.9)
    y_va = system(u_va)
    model = NarxModel(ExactGP(), lags=2).fit(u_id, y_id, rng=np.random.default_rng(1))
    y_sim = model.simulate(u_va, y_va[:2])
    err = float(np.sqrt(np.mean((y_sim - y_va) ** 2)))
    assert err < bound
    assert np.std(y_va) > 20 * bound          # the bound is small next to the motion


def test_multi_input_with_delay_and_segments():
    rng = np.random.default_rng(3)

    def sys2(u):
        y = np.zeros(len(u))
        for t in range(3, len(u)):
            y[t] = 0.7 * y[t - 1] + 0.4 * u[t - 2, 0] - 0.3 * np.sin(2.0 * u[t - 2, 1])
        return y

    recs = [np.column_stack([steps(250, rng), steps(250, rng)]) for _ in range(2)]
    ys = [sys2(u) + 0.005 * rng.normal(size=250) for u in recs]
    model = NarxModel(ExactGP(), lags=2, delay=1).fit(recs, ys)
    assert model.n_inputs == 2 and model.gp.input_dim == 6
    assert model.gp.inputs.shape[0] == 2 * (250 - 3)      # no regressor straddles the records
    u_va = np.column_stack([steps(300, rng), steps(300, rng)])
    y_va = sys2(u_va)
    err = np.sqrt(np.mean((model.simulate(u_va, y_va[:3]) - y_va) ** 2))
    assert err < 0.02


def test_predict_next_is_the_simulation_step():
    rng = np.random.default_rng(4)
    u = steps(300, rng)
    y = nonlinear_system(u) + 0.01 * rng.normal(size=300)
    model = NarxModel(SparseGP(n_inducing=40), lags=2).fit(u, y, restarts=1)
    y_sim = model.simulate(u[:60], y[:2])
    for t in (2, 3, 30, 59):
        assert model.predict_next(y_sim[:t], u[:t]) == y_sim[t]
    x, _ = regressors(u[:60], y_sim, lags=2)
    np.testing.assert_allclose(model.gp.predict(x), y_sim[2:], rtol=0, atol=1e-9)


def test_variance_propagation_matches_monte_carlo():
    """First-order (Taylor) variance against sampled free runs that draw each fed-back
    output from the GP's predictive distribution: within 25 % at every horizon checked."""
    rng = np.random.default_rng(5)
    u = steps(400, rng)
    y = linear_system(u) + 0.05 * rng.normal(size=400)
    model = NarxModel(ExactGP(), lags=2).fit(u, y)
    u_va = steps(60, np.random.default_rng(8), -0.9, 0.9)
    y0 = linear_system(u_va)[:2]
    mean, var = model.simulate(u_va, y0, propagate_var=True)
    assert var[0] == 0.0 and var[1] == 0.0 and np.all(var[2:] > 0.0)
    np.testing.assert_allclose(mean, model.simulate(u_va, y0), rtol=0, atol=1e-8)
    runs = 400
    ys = np.empty((runs, len(u_va)))
    ys[:, :2] = y0
    for t in range(2, len(u_va)):
        x = np.column_stack([ys[:, t - 1], ys[:, t - 2], np.full(runs, u_va[t - 1]), np.full(runs, u_va[t - 2])])
        m, v = model.gp.predict(x, return_var=True)
        ys[:, t] = m + np.sqrt(v) * rng.normal(size=runs)
    mc = ys.var(axis=0, ddof=1)
    for t in (2, 5, 15, 40, 59):
        assert var[t] == pytest.approx(mc[t], rel=0.25)
    assert var[40] > 2.0 * var[2]            # uncertainty grows as errors are fed back


def test_yaml_round_trip_simulates_bit_identically():
    rng = np.random.default_rng(6)
    u = steps(200, rng)
    y = nonlinear_system(u) + 0.01 * rng.normal(size=200)
    for gp in (ExactGP(), SparseGP(n_inducing=30, method="vfe")):
        model = NarxModel(gp, lags=2).fit(u, y)
        loaded = NarxModel.from_dict(yaml.safe_load(yaml.safe_dump(model.to_dict())), "m.yaml", "thrust")
        assert (loaded.lags, loaded.delay, loaded.n_inputs) == (2, 0, 1)
        a, va = model.simulate(u, y[:2], propagate_var=True)
        b, vb = loaded.simulate(u, y[:2], propagate_var=True)
        assert np.array_equal(a, b) and np.array_equal(va, vb)


def test_from_dict_rejects_inconsistent_files():
    rng = np.random.default_rng(7)
    u = steps(100, rng)
    d = NarxModel(ExactGP(), lags=2).fit(u, nonlinear_system(u), restarts=1).to_dict()
    with pytest.raises(SchemaError, match="'thrust.gp'"):
        NarxModel.from_dict({**d, "lags": 3}, "m.yaml", "thrust")
    with pytest.raises(SchemaError, match="'thrust.gp.alpha'"):
        NarxModel.from_dict({**d, "gp": {k: v for k, v in d["gp"].items() if k != "alpha"}}, "m.yaml", "thrust")
    with pytest.raises(SchemaError, match="'thrust.lags'"):
        NarxModel.from_dict({**d, "lags": 0}, "m.yaml", "thrust")
    with pytest.raises(RuntimeError):
        NarxModel(ExactGP()).simulate(u, [0.0, 0.0])


def test_linear_mean_round_trip_and_rest_equilibrium():
    """With a linear (ARX) mean the GP models only the residual: the model round-trips
    bit-identically, its gradient includes the linear part, and at rest far from the data it
    reverts to the linear map's equilibrium instead of the GP's constant prior mean."""
    rng = np.random.default_rng(8)
    u = steps(300, rng)
    y = nonlinear_system(u) + 0.01 * rng.normal(size=300)
    model = NarxModel(ExactGP(), lags=2, linear_mean=True).fit(u, y, restarts=1)
    assert model.coef is not None and model.coef.shape == (4,)
    loaded = NarxModel.from_dict(yaml.safe_load(yaml.safe_dump(model.to_dict())), "m.yaml", "yaw_rate")
    a, va = model.simulate(u, y[:2], propagate_var=True)
    b, vb = loaded.simulate(u, y[:2], propagate_var=True)
    assert np.array_equal(a, b) and np.array_equal(va, vb)
    assert np.sqrt(np.mean((a - y) ** 2)) < 0.05
    x_far = np.array([50.0, 50.0, 0.0, 0.0])  # far outside the data: the GP part vanishes
    lin = float(model.coef @ x_far) + model.coef0
    assert model.mean_one(x_far) == pytest.approx(lin, abs=1e-3)
    d = model.to_dict()
    with pytest.raises(SchemaError, match="'yaw_rate.linear_mean'"):
        NarxModel.from_dict({**d, "linear_mean": d["linear_mean"][:-1]}, "m.yaml", "yaw_rate")


def _biased_odd_system(u: np.ndarray, y_c: float) -> np.ndarray:
    """nonlinear_system shifted to a trim: odd about (u = 0, y = y_c)."""
    return nonlinear_system(u) + y_c


@pytest.mark.parametrize("make, tol", [(lambda: ExactGP(), 1e-9), (lambda: SparseGP(40, "vfe"), 1e-7)],
                         ids=["exact", "sparse"])  # sparse: rounding of its worse-conditioned solve
def test_odd_about_makes_the_mean_odd_and_rest_exact(make, tol):
    """odd_about = (y_c, u_c): the posterior mean satisfies f(2c - x) = 2 y_c - f(x) at any
    input (mirrored training rows; mirrored inducing inputs for the sparse GP), so a free
    run at rest stays exactly at the trim, even trained on data whose input is not
    balanced (an offset the plain GP keeps)."""
    rng = np.random.default_rng(21)
    y_c = 0.05
    u = steps(400, rng, -0.6, 1.0)            # unbalanced: mean input ~0.2
    y = _biased_odd_system(u, y_c) + 0.02 * rng.normal(size=400)
    model = NarxModel(make(), lags=2, odd_about=(y_c, 0.0)).fit(u, y, restarts=1, rng=np.random.default_rng(2))
    centre = np.array([y_c, y_c, 0.0, 0.0])
    xs = np.random.default_rng(3).uniform(-1.0, 1.0, (50, 4)) + centre
    for x in xs:
        assert model.mean_one(2 * centre - x) == pytest.approx(2 * y_c - model.mean_one(x), abs=tol)
    rest = model.simulate(np.zeros(300), [y_c, y_c])
    assert np.max(np.abs(rest - y_c)) < tol
    plain = NarxModel(make(), lags=2).fit(u, y, restarts=1, rng=np.random.default_rng(2))
    drift = plain.simulate(np.zeros(300), [y_c, y_c])
    assert np.max(np.abs(drift - y_c)) > 1e-4    # what the symmetry removes


def test_process_mean_is_the_exact_one_step_fopdt():
    """process_mean(Fopdt) at the NARX rate reproduces the process model's own simulation
    sample for sample (fractional dead time included), so a GP on top of it that learns a
    zero residual is the process model."""
    from models.narx import process_mean
    from models.process import Fopdt

    pm = Fopdt(k=1.2, tp_s=0.09, td_s=0.065, bias=0.01)
    ts = 0.02
    u = steps(500, np.random.default_rng(4))
    y = pm.simulate(u, ts, 0.01)
    delay = int(np.floor(pm.td_s / ts))
    coef = process_mean(pm, ts, 2, delay)
    x, t = regressors(u, y, 2, delay)
    np.testing.assert_allclose(x @ coef[:-1] + coef[-1], t, rtol=0, atol=1e-12)
    assert coef[1] == 0.0                        # y(t-2) is not in a first-order map
    # one lag: the fractional-delay term folds into the only input slot
    c1 = process_mean(pm, ts, 1, delay)
    assert c1[1] == pytest.approx(coef[2] + coef[3]) and c1[0] == coef[0]
    # a static gain: the latest held command, no output feedback
    from models.process import StaticGain

    np.testing.assert_array_equal(process_mean(StaticGain(19.5, 1.1), ts, 2, 0), [0.0, 0.0, 19.5, 0.0, 1.1])


def test_fixed_linear_mean_and_odd_round_trip_bit_identically():
    """A model fitted on a fixed (process-model) mean with odd symmetry saves both; the
    loaded model simulates bit-identically and bad values are errors naming the key."""
    from models.narx import process_mean
    from models.process import Fopdt

    pm = Fopdt(k=1.0, tp_s=0.1, td_s=0.0, bias=0.0)
    rng = np.random.default_rng(5)
    u = steps(300, rng)
    y = nonlinear_system(u) + 0.01 * rng.normal(size=300)
    coef = process_mean(pm, 0.04, 2, 0)
    model = NarxModel(ExactGP(), lags=2, linear_mean=coef, odd_about=(0.0, 0.0)).fit(u, y, restarts=1)
    np.testing.assert_array_equal(np.append(model.coef, model.coef0), coef)
    d = yaml.safe_load(yaml.safe_dump(model.to_dict()))
    assert d["odd_about"] == [0.0, 0.0]
    loaded = NarxModel.from_dict(d, "m.yaml", "roll")
    assert np.array_equal(model.simulate(u, y[:2]), loaded.simulate(u, y[:2]))
    assert loaded.to_dict() == model.to_dict()
    with pytest.raises(SchemaError, match="'roll.odd_about'"):
        NarxModel.from_dict({**d, "odd_about": [0.0]}, "m.yaml", "roll")
    with pytest.raises(ValueError, match="coefficients"):
        NarxModel(ExactGP(), lags=2, linear_mean=coef[:-1]).fit(u, y, restarts=1)


def test_training_set_mirrors_and_thins_in_pairs():
    from models.narx import training_set

    u = np.linspace(-1.0, 2.0, 60)
    y = 0.5 * u + 0.3
    parts = [regressors(u, y, 2)]
    x, t, coef = training_set(parts, 2, 1, odd_about=(0.3, 0.0), n_max=20)
    assert x.shape == (20, 4) and coef is None
    centre = np.array([0.3, 0.3, 0.0, 0.0])
    np.testing.assert_array_equal(x[10:], 2 * centre - x[:10])
    np.testing.assert_array_equal(t[10:], 0.6 - t[:10])
    assert np.allclose(x.mean(0), centre) and np.isclose(t.mean(), 0.3)
    with pytest.raises(ValueError, match="odd_about"):
        training_set(parts, 2, 1, odd_about=(0.3,))
