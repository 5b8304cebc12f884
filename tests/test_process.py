"""Process models: exact discretisation (incl. fractional delay), steppers, free-run fits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ground.identify import fit_arx, fit_fopdt, fit_percent, fit_static, rmse
from models.arx import Arx
from models.process import Fopdt, StaticGain


def _fine_reference(m: Fopdt, u: np.ndarray, dt: float, y0: float, sub: int = 2000) -> np.ndarray:
    """Brute force: integrate Tp y' = -y + K u(t - Td) + bias on a grid 2000x finer, with the
    held input looked up at the delayed time (exact exponential update per fine step)."""
    h = dt / sub
    y = y0
    out = [y0]
    a = math.exp(-h / m.tp_s)
    for k in range(len(u) - 1):
        for j in range(sub):
            t_mid = k * dt + (j + 0.5) * h - m.td_s
            idx = int(math.floor(t_mid / dt))
            ud = u[0] if idx < 0 else u[idx]
            y = a * y + (1 - a) * (m.k * ud + m.bias)
        out.append(y)
    return np.array(out)


@pytest.mark.parametrize("td", [0.0, 0.01, 0.0137, 0.05])
def test_discretisation_is_exact_with_fractional_delay(td):
    m = Fopdt(k=1.3, tp_s=0.08, td_s=td, bias=0.02)
    rng = np.random.default_rng(1)
    u = np.repeat(rng.uniform(-1, 1, 12), 3)
    dt = 0.01
    y = m.simulate(u, dt, y0=0.1)
    ref = _fine_reference(m, u, dt, 0.1)
    assert np.max(np.abs(y - ref)) < 2e-4  # fine-grid midpoint lookup error only


def test_step_response_values():
    m = Fopdt(k=2.0, tp_s=0.1, td_s=0.025)
    dt = 0.005
    u = np.ones(200)
    y = m.simulate(u, dt, 0.0, u_before=0.0)
    t = np.arange(200) * dt
    expect = np.where(t > 0.025, 2.0 * (1 - np.exp(-(t - 0.025) / 0.1)), 0.0)
    assert np.max(np.abs(y - expect)) < 1e-12


def test_stepper_equals_vectorised_and_rates_agree():
    m = Fopdt(k=0.9, tp_s=0.05, td_s=0.0333, bias=-0.01)
    rng = np.random.default_rng(2)
    u100 = np.repeat(rng.uniform(-0.3, 0.3, 50), 5)
    y_vec = m.simulate(u100, 0.01, 0.05, u_before=m.steady_input(0.05))
    st = m.stepper(0.01, 0.05)
    y_st = [0.05] + [st.step(float(x)) for x in u100[:-1]]
    assert np.allclose(y_vec, y_st, atol=1e-13)
    # the same held input at 400 Hz gives the same outputs at the 100 Hz instants
    st4 = m.stepper(0.0025, 0.05)
    y4 = [0.05]
    for x in u100[:-1]:
        for _ in range(4):
            v = st4.step(float(x))
        y4.append(v)
    assert np.allclose(y_vec, y4, atol=1e-12)


def test_fopdt_validation():
    with pytest.raises(ValueError):
        Fopdt(1.0, 0.0, 0.1)
    with pytest.raises(ValueError):
        Fopdt(1.0, 0.1, -0.1)


def test_fit_recovers_parameters_with_noise():
    true = Fopdt(k=1.1, tp_s=0.12, td_s=0.047, bias=0.01)
    rng = np.random.default_rng(3)
    dt = 0.01
    u = np.repeat(rng.choice([-0.2, 0.2], 120), 25)
    y = true.simulate(u, dt, 0.0) + rng.normal(0, 0.003, len(u))
    fit = fit_fopdt([(u, y)], dt)
    m = fit.model
    assert abs(m.k - 1.1) < 0.01 and abs(m.tp_s - 0.12) < 0.005 and abs(m.td_s - 0.047) < 0.003
    assert abs(m.bias - 0.01) < 0.003
    for name, v in (("k", 1.1), ("tp_s", 0.12), ("td_s", 0.047)):
        assert 0 < fit.stderr[name] < 0.01
        assert abs(getattr(m, name) - v) < 6 * fit.stderr[name] + 1e-3
    assert fit.rmse == pytest.approx(0.003, rel=0.1)


def test_static_gain_fit_and_metrics():
    rng = np.random.default_rng(4)
    u = rng.uniform(0.3, 0.6, 500)
    y = 21.0 * u + 0.4 + rng.normal(0, 0.05, 500)
    f = fit_static([(u, y)])
    assert isinstance(f.model, StaticGain)
    assert f.model.k == pytest.approx(21.0, abs=0.1) and f.model.bias == pytest.approx(0.4, abs=0.05)
    assert rmse(np.zeros(3), np.array([3.0, 4.0, 0.0])) == pytest.approx(math.sqrt(25 / 3))
    assert fit_percent(y, y) == 100.0
    assert fit_percent(np.full_like(y, y.mean()), y) == pytest.approx(0.0, abs=1e-9)


def test_arx_recovers_known_system_and_delay():
    true = Arx(a1=-1.5, a2=0.6, b=0.1, c=0.0, nk=3, dt_s=0.01)
    rng = np.random.default_rng(5)
    u = np.repeat(rng.uniform(-1, 1, 80), 10)
    y = true.simulate(u, 0.0, 0.0)
    f = fit_arx([(u, y)], 0.01, max_delay_s=0.06)
    assert f.model.nk == 3
    assert f.model.a1 == pytest.approx(-1.5, abs=1e-6) and f.model.b == pytest.approx(0.1, abs=1e-6)
    assert f.fit_pct > 99.9
