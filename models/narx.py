"""NARX models over a GP (DESIGN §3): y(t) = f(x(t)) + e with the regressor
x(t) = [y(t-1) .. y(t-L), u(t-1-d) .. u(t-L-d)], L = `lags` (2 by default), d = `delay` extra
input dead time in samples (0 by default). With m inputs each u(t-k) contributes its m
values in input order, lag by lag: [u_1(t-1), .., u_m(t-1), u_1(t-2), ..].

Fit is one-step (regressors from measured outputs); validation is the free-run simulation,
which feeds its own predictions back.

Odd symmetry (`odd_about`): attitude and yaw-rate loops of a symmetric vehicle respond to a
mirrored command with the mirrored output about their trim (u_c, y_c). Training on every
regressor row and its mirror 2c - x (target 2 y_c - y) makes the posterior mean exactly odd
about that point: f(2c - x) = 2 y_c - f(x), so at rest (u = u_c, y = y_c) the model stays
there. Without it a GP-NARX has a small free-run offset wherever the data are not perfectly
balanced, and an offset in yaw rate is integrated into yaw, which rotates the horizontal
accelerations of the whole vehicle (thesis Table II).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from models.gp import SparseGP, gp_from_dict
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


def process_mean(model: Any, ts_s: float, lags: int, delay: int) -> np.ndarray:
    """Linear-mean coefficients (regressor order, then the constant) that make the NARX
    mean the process model's exact one-step map at the NARX sample time ts_s:
    y(t) = a y(t-1) + b0 u(t-1-n) + b1 u(t-2-n) + c (models.process.Fopdt.discretise).
    An input term outside the regressor's input lags (short L) goes to the nearest one.
    A static gain y = k u + bias (no dynamics, models.process.StaticGain) becomes
    y(t) = k u(t-1-delay) + bias: the latest command the regressor holds."""
    if not hasattr(model, "discretise"):
        coef = np.zeros(2 * lags + 1)
        coef[lags], coef[-1] = model.k, model.bias
        return coef
    dd = model.discretise(ts_s)
    coef = np.zeros(2 * lags + 1)
    coef[0] = dd.a
    for j, b in ((dd.n - delay, dd.b0), (dd.n - delay + 1, dd.b1)):
        coef[lags + min(max(j, 0), lags - 1)] += b
    coef[-1] = dd.c
    return coef


def training_set(parts: Sequence[tuple[np.ndarray, np.ndarray]], lags: int, n_inputs: int,
                 linear_mean: bool | Sequence[float] = False, odd_about: Sequence[float] | None = None,
                 n_max: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(X, target, linear-mean coefficients or None) for the GP from per-record regressors.

    odd_about = [y_c, u_c1 .. u_cm] appends every row's mirror (see the module doc).
    linear_mean True: a linear (ARX) mean by least squares on all rows (mirrored ones
    included, so it is odd about the same point); a sequence: those fixed coefficients
    (e.g. process_mean). The GP gets the residual. n_max thins the rows evenly in
    time; with odd_about the originals are thinned to n_max // 2 and each keeps its mirror,
    so the set stays exactly symmetric."""
    x = np.vstack([p[0] for p in parts])
    t = np.concatenate([p[1] for p in parts])
    n = len(t)
    if odd_about is not None:
        c = np.asarray(odd_about, dtype=float)
        if c.shape != (1 + n_inputs,):
            raise ValueError(f"odd_about needs {1 + n_inputs} numbers (y, then each input), got {c.size}")
        centre = np.concatenate([np.full(lags, c[0]), np.tile(c[1:], lags)])
        x = np.vstack([x, 2.0 * centre - x])
        t = np.concatenate([t, 2.0 * c[0] - t])
    coef = None
    if linear_mean is not False:
        a = np.hstack([x, np.ones((len(t), 1))])
        if linear_mean is True:
            coef = np.linalg.lstsq(a, t, rcond=None)[0]
        else:
            coef = np.asarray(linear_mean, dtype=float)
            if coef.shape != (x.shape[1] + 1,):
                raise ValueError(f"linear mean needs {x.shape[1] + 1} coefficients, got {coef.size}")
        t = t - a @ coef
    if n_max is not None:
        half = n_max // 2 if odd_about is not None else n_max
        if n > half:
            keep = np.linspace(0, n - 1, half).round().astype(int)
            keep = np.concatenate([keep, keep + n]) if odd_about is not None else keep
            x, t = x[keep], t[keep]
    return x, t, coef


class NarxModel:
    """A GP (ExactGP or SparseGP) used as the NARX map f, optionally on top of a linear
    mean: f(x) = c·x + c0 + GP(x). The linear mean carries the dynamics' gain and
    equilibrium, so far from the data (and at rest) the model reverts to it rather than to
    the GP's constant prior mean, which biases integrated outputs (yaw from yaw rate).
    linear_mean True fits it by one-step least squares (ARX); a sequence of D + 1 numbers
    fixes it, e.g. the free-run-fitted process model's one-step map (process_mean), so the
    GP only models what that model misses.
    odd_about = [y_c, u_c1 .. u_cm] fits an odd map about that trim (module doc); it is
    stored with the model as a record of how it was trained (predictions need only the GP)."""

    def __init__(self, gp: GPBase, lags: int = 2, delay: int = 0, linear_mean: bool | Sequence[float] = False,
                 odd_about: Sequence[float] | None = None):
        if lags < 1 or delay < 0:
            raise ValueError(f"need lags >= 1 and delay >= 0, got {lags}, {delay}")
        self.gp = gp
        self.lags = int(lags)
        self.delay = int(delay)
        self.n_inputs: int | None = None
        self.linear_mean = linear_mean if isinstance(linear_mean, bool) else [float(v) for v in linear_mean]
        self.odd_about = None if odd_about is None else [float(v) for v in odd_about]
        self.coef: np.ndarray | None = None  # linear mean: (D,) coefficients, then the bias
        self.coef0 = 0.0
        self.n_train: int | None = None  # GP training rows of the last fit (not stored)

    def mean_one(self, x: np.ndarray) -> float:
        """Posterior mean at one regressor (the emulator's path)."""
        m = self.gp.predict_mean_one(x)
        return m if self.coef is None else m + float(self.coef @ x) + self.coef0

    @property
    def start(self) -> int:
        """Samples of history the first prediction needs (L + d)."""
        return self.lags + self.delay

    def fit(self, u: Any, y: Any, n_max: int | None = None, **fit_kwargs: Any) -> "NarxModel":
        """One-step fit. u, y: one record, or lists of records (separate flights or
        segments; regressors never straddle two). n_max thins the training rows evenly
        (training_set); fit_kwargs go to the GP's fit."""
        if isinstance(y, (list, tuple)):
            parts = [regressors(ui, yi, self.lags, self.delay) for ui, yi in zip(u, y, strict=True)]
            if not parts:
                raise ValueError("no records to fit")
            self.n_inputs = _as_inputs(u[0]).shape[1]
        else:
            parts = [regressors(u, y, self.lags, self.delay)]
            self.n_inputs = _as_inputs(u).shape[1]
        x, t, coef = training_set(parts, self.lags, self.n_inputs, self.linear_mean, self.odd_about, n_max)
        self.n_train = len(t)
        if coef is not None:
            self.coef, self.coef0 = coef[:-1].copy(), float(coef[-1])
        if self.odd_about is not None and isinstance(self.gp, SparseGP):
            fit_kwargs.setdefault("odd", True)  # mirrored inducing inputs: the sparse mean stays odd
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
        if self.odd_about is not None:
            d["odd_about"] = list(self.odd_about)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "<dict>", prefix: str = "") -> "NarxModel":
        f = Fields(d, source, prefix)
        lags = f.get_int("lags", min=1)
        delay = f.get_int("delay", min=0)
        n_inputs = f.get_int("n_inputs", min=1)
        gp = gp_from_dict(f.get_any("gp"), source, f.key("gp"))
        lin = f.get_floats("linear_mean") if f.has("linear_mean") else None
        odd = f.get_floats("odd_about", length=1 + n_inputs) if f.has("odd_about") else None
        f.done()
        if gp.input_dim != lags * (1 + n_inputs):
            raise f.error("gp", f"has {gp.input_dim} inputs, lags {lags} and n_inputs {n_inputs} "
                                f"need {lags * (1 + n_inputs)}")
        m = cls(gp, lags, delay, linear_mean=False if lin is None else list(lin), odd_about=odd)
        m.n_inputs = n_inputs
        if lin is not None:
            if len(lin) != gp.input_dim + 1:
                raise f.error("linear_mean", f"needs {gp.input_dim + 1} numbers, got {len(lin)}")
            m.coef, m.coef0 = np.array(lin[:-1], dtype=float), float(lin[-1])
        return m
