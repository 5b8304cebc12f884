"""NARX models over a GP (DESIGN §3): y(t) = f(x(t)) + e with the regressor
x(t) = [y(t-1) .. y(t-L), u(t-1-d) .. u(t-L-d)], L = `lags` (2 by default), d = `delay` extra
input dead time in samples (0 by default). With m inputs each u(t-k) contributes its m
values in input order, lag by lag: [u_1(t-1), .., u_m(t-1), u_1(t-2), ..].

Fit is one-step (regressors from measured outputs); validation is the free-run simulation,
which feeds its own predictions back.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from models.gp import gp_from_dict
from models.gp_base import GPBase
from models.schema import Fields


def _as_inputs(u: Any) -> np.ndarray:
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    if u.ndim != 2:
        raise ValueError(f"u must be (n,) or (n, m), got shape {u.shape}")
    return u


def regressors(u: Any, y: Any, lags: int = 2, delay: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(X, target): one row per t = L+d .. n-1, X (n-L-d, L + L m), target y[L+d:]."""
    if lags < 1 or delay < 0:
        raise ValueError(f"need lags >= 1 and delay >= 0, got {lags}, {delay}")
    u = _as_inputs(u)
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    if y.ndim != 1 or u.shape[0] != n:
        raise ValueError(f"need y (n,) and u (n, m) of the same length, got {y.shape}, {u.shape}")
    t0 = lags + delay
    if n <= t0:
        raise ValueError(f"need more than {t0} samples, got {n}")
    cols = [y[t0 - k: n - k, None] for k in range(1, lags + 1)]
    cols += [u[t0 - k - delay: n - k - delay] for k in range(1, lags + 1)]
    return np.hstack(cols), y[t0:].copy()


class NarxModel:
    """A GP (ExactGP or SparseGP) used as the NARX map f, optionally on top of a linear
    (ARX) mean: f(x) = c·x + c0 + GP(x). The linear mean carries the dynamics' gain and
    equilibrium, so far from the data (and at rest) the model reverts to the ARX map rather
    than to the GP's constant prior mean, which biases integrated outputs (yaw from yaw rate)."""

    def __init__(self, gp: GPBase, lags: int = 2, delay: int = 0, linear_mean: bool = False):
        if lags < 1 or delay < 0:
            raise ValueError(f"need lags >= 1 and delay >= 0, got {lags}, {delay}")
        self.gp = gp
        self.lags = int(lags)
        self.delay = int(delay)
        self.n_inputs: int | None = None
        self.linear_mean = bool(linear_mean)
        self.coef: np.ndarray | None = None  # linear mean: (D,) coefficients, then the bias
        self.coef0 = 0.0

    def mean_one(self, x: np.ndarray) -> float:
        """Posterior mean at one regressor (the emulator's path)."""
        m = self.gp.predict_mean_one(x)
        return m if self.coef is None else m + float(self.coef @ x) + self.coef0

    @property
    def start(self) -> int:
        """Samples of history the first prediction needs (L + d)."""
        return self.lags + self.delay

    def fit(self, u: Any, y: Any, **fit_kwargs: Any) -> "NarxModel":
        """One-step fit. u, y: one record, or lists of records (separate flights or
        segments; regressors never straddle two). fit_kwargs go to the GP's fit."""
        if isinstance(y, (list, tuple)):
            parts = [regressors(ui, yi, self.lags, self.delay) for ui, yi in zip(u, y, strict=True)]
            if not parts:
                raise ValueError("no records to fit")
            x = np.vstack([p[0] for p in parts])
            t = np.concatenate([p[1] for p in parts])
            self.n_inputs = _as_inputs(u[0]).shape[1]
        else:
            x, t = regressors(u, y, self.lags, self.delay)
            self.n_inputs = _as_inputs(u).shape[1]
        if self.linear_mean:
            a = np.hstack([x, np.ones((x.shape[0], 1))])
            c = np.linalg.lstsq(a, t, rcond=None)[0]
            self.coef, self.coef0 = c[:-1].copy(), float(c[-1])
            t = t - a @ c
        self.gp.fit(x, t, **fit_kwargs)
        return self

    def _check(self, u: np.ndarray) -> None:
        if self.n_inputs is None or not self.gp.fitted:
            raise RuntimeError("NarxModel is not fitted")
        if u.shape[1] != self.n_inputs:
            raise ValueError(f"u must have {self.n_inputs} columns, got {u.shape[1]}")

    def simulate(self, u: Any, y_init: Sequence[float], propagate_var: bool = False):
        """Free-run simulation over the inputs u (n,) / (n, m): y[:L+d] = y_init[:L+d], then
        each prediction is fed back as the next regressor's output history.

        With propagate_var, also returns the variance of each simulated output by first-order
        (Taylor) propagation: the GP's predictive variance (noise included) plus
        g^T S g, with g the gradient of the posterior mean with respect to the fed-back
        outputs and S the running covariance of those outputs (cross-lag terms kept).
        The initial samples are taken as known (variance 0)."""
        u = _as_inputs(u)
        self._check(u)
        n, L, d = u.shape[0], self.lags, self.delay
        t0 = self.start
        y0 = np.asarray(y_init, dtype=float).ravel()
        if y0.size < t0:
            raise ValueError(f"y_init needs {t0} samples, got {y0.size}")
        yh = np.empty(n)
        yh[:t0] = y0[:t0]
        var = np.zeros(n)
        s = np.zeros((L, L))
        x = np.empty(L + L * u.shape[1])
        gp = self.gp
        for t in range(t0, n):
            x[:L] = yh[t - L: t][::-1]
            x[L:] = u[t - L - d: t - d][::-1].ravel()
            if not propagate_var:
                yh[t] = self.mean_one(x)
                continue
            mean, grad = gp.predict_mean_grad_one(x)
            if self.coef is not None:
                mean, grad = mean + float(self.coef @ x) + self.coef0, grad + self.coef
            _, v_gp = gp.predict(x[None, :], return_var=True)
            gy = grad[:L]
            sg = s @ gy
            yh[t] = mean
            var[t] = float(v_gp[0]) + float(gy @ sg)
            s_new = np.empty_like(s)
            s_new[0, 0] = var[t]
            s_new[0, 1:] = sg[:-1]
            s_new[1:, 0] = sg[:-1]
            s_new[1:, 1:] = s[:-1, :-1]
            s = s_new
        return (yh, var) if propagate_var else yh

    def predict_next(self, y_hist: np.ndarray, u_hist: np.ndarray) -> float:
        """The next output from time-ordered histories (oldest first; the last row is t-1):
        y_hist (>= L,) and u_hist (>= L+d, m) or (>= L+d,). Uses the GP's fast mean path."""
        L, d = self.lags, self.delay
        uh = u_hist[len(u_hist) - L - d: len(u_hist) - d][::-1]
        return self.mean_one(np.concatenate((y_hist[: -L - 1: -1], uh.ravel())))

    def to_dict(self) -> dict[str, Any]:
        if self.n_inputs is None:
            raise RuntimeError("NarxModel is not fitted")
        d = {"lags": self.lags, "delay": self.delay, "n_inputs": self.n_inputs, "gp": self.gp.to_dict()}
        if self.coef is not None:
            d["linear_mean"] = [float(v) for v in self.coef] + [self.coef0]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "<dict>", prefix: str = "") -> "NarxModel":
        f = Fields(d, source, prefix)
        lags = f.get_int("lags", min=1)
        delay = f.get_int("delay", min=0)
        n_inputs = f.get_int("n_inputs", min=1)
        gp = gp_from_dict(f.get_any("gp"), source, f.key("gp"))
        lin = f.get_floats("linear_mean") if f.has("linear_mean") else None
        f.done()
        if gp.input_dim != lags * (1 + n_inputs):
            raise f.error("gp", f"has {gp.input_dim} inputs, lags {lags} and n_inputs {n_inputs} "
                                f"need {lags * (1 + n_inputs)}")
        m = cls(gp, lags, delay, linear_mean=lin is not None)
        m.n_inputs = n_inputs
        if lin is not None:
            if len(lin) != gp.input_dim + 1:
                raise f.error("linear_mean", f"needs {gp.input_dim + 1} numbers, got {len(lin)}")
            m.coef, m.coef0 = np.array(lin[:-1], dtype=float), float(lin[-1])
        return m
