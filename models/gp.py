"""Gaussian-process regression (DESIGN §3): the exact GP here, the sparse one in
models.gp_sparse (re-exported), both with the same interface.

Squared-exponential ARD kernel C(xp, xq) = v1 exp(-1/2 sum_d w_d (xp_d - xq_d)^2) plus noise
v0; hyperparameters by maximum log marginal likelihood with the analytic gradient (L-BFGS-B
in log space, a few restarts); inputs and outputs standardised internally.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import linalg

from models import gp_kernel as gk
from models.gp_base import GPBase, check_training_data
from models.gp_sparse import SparseGP
from models.schema import Fields, SchemaError

__all__ = ["ExactGP", "SparseGP", "gp_from_dict", "check_training_data", "SchemaError"]


class ExactGP(GPBase):
    """Exact GP regression: O(N^3) fit, O(N) mean per point.

    fit() maximises the exact log marginal likelihood; with `hyper_subset` the search runs on
    a random subset of that many points (the hyperparameters of a smooth map are well
    determined by a few hundred samples), and the final posterior always uses every point.
    """

    TYPE = "exact"

    def __init__(self, ard: bool = True):
        super().__init__(ard)
        self._train: tuple[np.ndarray, np.ndarray] | None = None   # standardised (X, y)

    def fit(self, x: Any, y: Any, restarts: int = 3, rng: np.random.Generator | None = None,
            max_iter: int = 200, hyper_subset: int | None = None,
            theta: Any = None) -> "ExactGP":
        """Fit on X (N, D), y (N,). `theta` (log space) skips the search and uses it as is.
        `rng` draws the restarts and the subset (default: a fixed seed, so fits repeat)."""
        x, y = check_training_data(x, y)
        rng = rng if rng is not None else np.random.default_rng(0)
        self.scaler = gk.Standardiser.fit(x, y)
        xs, ys = self.scaler.x(x), self.scaler.y(y)
        self._train = (xs, ys)
        n_w = x.shape[1] if self.ard else 1
        if theta is not None:
            theta = np.asarray(theta, dtype=float)
            if theta.shape != (n_w + 2,):
                raise ValueError(f"theta must have {n_w + 2} entries, got {theta.shape}")
            self.theta = theta.copy()
        else:
            self.theta = gk.search_exact(xs, ys, n_w, restarts, rng, max_iter, hyper_subset)
        self.inputs = x.copy()
        h = gk.unpack(self.theta, x.shape[1])
        chol = self._factor(xs, h)
        self.alpha = linalg.cho_solve((chol, True), ys, check_finite=False)
        self._build_cache()
        self._var_cache = chol
        return self

    @staticmethod
    def _factor(xs: np.ndarray, h: gk.Hyper) -> np.ndarray:
        k = gk.se(xs, xs, h.w, h.v1)
        k.flat[:: xs.shape[0] + 1] += h.v0
        return gk.cholesky_jitter(k)

    def log_marginal_likelihood(self, theta: Any) -> tuple[float, np.ndarray]:
        """(L, dL/dtheta) on the standardised data of the last fit; theta in log space
        [log w.., log v0, log v1]."""
        if self._train is None:
            raise RuntimeError("log_marginal_likelihood needs the training data of a fit()")
        return gk.exact_lml(np.asarray(theta, dtype=float), *self._train)

    def _explained(self, ks: np.ndarray) -> np.ndarray:
        # k*^T K^-1 k* = |L^-1 k*|^2; the factor is rebuilt from the stored inputs after a load
        if self._var_cache is None:
            self._var_cache = self._factor(self._zs, self._h)
        v = linalg.solve_triangular(self._var_cache, ks.T, lower=True, check_finite=False)
        return np.einsum("ij,ij->j", v, v)

    def to_dict(self) -> dict[str, Any]:
        """YAML-safe form: plain floats and lists (see GPBase._base_dict for the keys)."""
        return self._base_dict()

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "<dict>", prefix: str = "") -> "ExactGP":
        f = Fields(d, source, prefix)
        gp = cls()
        gp._load_base(f)
        f.done()
        gp._build_cache()
        return gp


def gp_from_dict(d: dict[str, Any], source: str = "<dict>", prefix: str = "") -> GPBase:
    """Load an ExactGP or SparseGP by the dictionary's `type`."""
    f = Fields(d, source, prefix)
    kind = f.get_str("type", choices=[ExactGP.TYPE, SparseGP.TYPE])
    cls = ExactGP if kind == ExactGP.TYPE else SparseGP
    return cls.from_dict(d, source, prefix)

