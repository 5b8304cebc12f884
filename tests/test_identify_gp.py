"""GP-NARX fitting in ground.identify: the prior means (zero / arx / process model), odd
symmetry about the trim, the sparse path, per-trial random streams, and the fit CLI's flags."""

from __future__ import annotations

import numpy as np
import pytest

from ground.cli import main
from ground.identify import FitOptions, fit_gp, select_gp
from models.hybrid import Subsystem, make_runner
from models.process import Fopdt

DT = 0.01
# a closed attitude loop with a trim: unit-ish gain, 90 ms lag, 60 ms dead time
PM = Fopdt(k=1.02, tp_s=0.09, td_s=0.06, bias=0.004)


def _record(seed: int, n: int = 3000, noise: float = 0.003):
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-0.1, 0.3, n // 50 + 1), 50)[:n]     # unbalanced input
    y = PM.simulate(u, DT, PM.bias) + 0.015 * np.tanh(5 * u) * (u > 0)  # a one-sided nonlinearity
    return u, y + noise * rng.normal(size=n)


def _rest_drift(g) -> float:
    run = make_runner(Subsystem("gp", None, g.model, g.dt_s))
    return abs(run.steady_output(0.0) - PM.bias)


@pytest.fixture(scope="module")
def data():
    return [_record(1)]


def test_process_mean_with_odd_symmetry_holds_the_trim_at_rest(data):
    """On the process model with odd symmetry the fitted GP-NARX rests exactly at the trim
    for a zero command (y = bias); the plain GP, trained on the same unbalanced data, does
    not. Its free run stays close to the data."""
    kw = dict(dt_s=DT, lags=2, delay_s=PM.td_s, decimate=4, n_max=300, hyper_subset=None, restarts=1)
    odd = fit_gp(data, mean="pm", odd_about=(PM.bias, 0.0), pm=PM, rng=np.random.default_rng(0), **kw)
    plain = fit_gp(data, mean="zero", rng=np.random.default_rng(0), **kw)
    assert _rest_drift(odd) < 1e-9
    assert _rest_drift(plain) > 1e-5
    assert odd.rmse < 0.01 and odd.model.odd_about == [PM.bias, 0.0]
    with pytest.raises(ValueError, match="needs the process model"):
        fit_gp(data, mean="pm", **kw)
    with pytest.raises(ValueError, match="mean must be"):
        fit_gp(data, mean="cubic", **kw)


def test_sparse_gp_path_fits(data):
    """--gp-sparse: every row into a sparse GP (this path used to pass the exact GP's
    hyper_subset to SparseGP.fit and fail)."""
    g = fit_gp(data, DT, 2, PM.td_s, 4, hyper_subset=400, sparse_inducing=60, restarts=1,
               rng=np.random.default_rng(0), mean="pm", odd_about=(PM.bias, 0.0), pm=PM)
    assert g.model.gp.inputs.shape[0] == 60 and g.n_train == 2 * (3000 // 4 - 3)
    assert g.rmse < 0.01 and _rest_drift(g) < 1e-7


def test_select_gp_trials_have_their_own_random_streams(data):
    """A candidate's GP (and so its score) does not depend on which other candidates are
    tried alongside it."""
    opts = FitOptions(gp_n_max=200, gp_hyper_subset=None, gp_restarts=1, gp_means=("zero", "pm"))
    _, _, a = select_gp(data, DT, PM.td_s, ((4, 2), (2, 2)), opts, np.random.default_rng(9), pm=PM)
    _, _, b = select_gp(data, DT, PM.td_s, ((8, 2), (4, 2)), opts, np.random.default_rng(9), pm=PM)
    assert set(a) == {"25Hz_L2_zero", "25Hz_L2_pm", "50Hz_L2_zero", "50Hz_L2_pm"}
    assert a["25Hz_L2_pm"] == b["25Hz_L2_pm"] and a["25Hz_L2_zero"] == b["25Hz_L2_zero"]


def test_fit_cli_rejects_bad_gp_flags(tmp_path, capsys):
    out = str(tmp_path / "m.yaml")
    assert main(["fit", str(tmp_path / "x.npz"), "--out", out, "--gp-odd", "roll,elevator"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--gp-odd" in err
    assert main(["fit", str(tmp_path / "x.npz"), "--out", out, "--gp-lags", "0"]) == 1
    assert "--gp-lags" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["fit", str(tmp_path / "x.npz"), "--out", out, "--gp-mean", "cubic"])
