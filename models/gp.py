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
from models import gp_sparse as sparse
from models.gp_base import GPBase, check_training_data
from models.gp_sparse import SparseGP
from models.schema import Fields, SchemaError

__all__ = ["ExactGP", "SparseGP", "gp_from_dict", "check_training_data", "SchemaError"]


# Where the VFE polish does not apply (its bound is loose), the automatic exact polish runs
# on at most this many random points: ~40 evaluations of O(1000^3), a few seconds.
EXACT_FALLBACK_POINTS = 1000


class ExactGP(GPBase):
    """Exact GP regression: O(N^3) fit, O(N) mean per point.

    Hyperparameters maximise the log marginal likelihood (analytic gradient, L-BFGS-B in
    log space) in two stages, because one exact evaluation costs O(N^3): the restarts are
    screened on the exact likelihood of 128 random points, then the best start is polished
    on all N points, by default with the VFE bound (64 k-means++ inducing inputs,
    O(N 64^2) per evaluation; it approaches the exact likelihood from below) where that
    bound is tight (models.gp_sparse.VFE_TIGHT), else with the exact likelihood (on at
    most EXACT_FALLBACK_POINTS random points), which hyper="exact" always uses, on all
    points or `hyper_subset` of them (hyper="screen": no polish). `polished_with` records the
    choice. The posterior (alpha) is exact, on all N.
    """

    TYPE = "exact"

    def fit(self, x: Any, y: Any, restarts: int = 3, rng: np.random.Generator | None = None,
            max_iter: int = 200, hyper: str = "vfe", polish_evals: int | None = None,
            hyper_subset: int | None = None, theta: Any = None) -> "ExactGP":
        """Fit on X (N, D), y (N,).

        restarts: L-BFGS-B starts (the first from the data scales, the others random around
        it); max_iter: iterations per run; hyper: "vfe", "exact" or "screen" (see the class);
        polish_evals caps the polish's evaluations (None: to convergence); hyper_subset
        polishes on a random subset of that many points instead of all N (the posterior
        still uses all N). theta (log space) skips the search and is used as is. rng draws
        the restarts, the subsets and the inducing inputs (default: a fixed seed, so fits
        repeat)."""
        if hyper not in ("vfe", "exact", "screen"):
            raise ValueError(f"hyper must be 'vfe', 'exact' or 'screen', got {hyper!r}")
        x, y, xs, ys, rng = self._start_fit(x, y, rng)
        if theta is not None:
            self.theta = self._check_theta(theta, x.shape[1])
        else:
            self.theta = self._screen(xs, ys, restarts, rng, max_iter)
            xh, yh = xs, ys
            if hyper_subset is not None and x.shape[0] > hyper_subset:
                idx = np.sort(rng.choice(x.shape[0], hyper_subset, replace=False))
                xh, yh = xs[idx], ys[idx]
            self.polished_with = "screen"
            if xh.shape[0] > gk.SCREEN_POINTS and hyper == "vfe":
                polished = sparse.vfe_polish(self.theta, xh, yh, rng, max_iter, polish_evals)
                if polished is None:          # VFE bound too loose for this data: exact,
                    hyper = "exact"           # on at most EXACT_FALLBACK_POINTS (O(N^3) each)
                    if xh.shape[0] > EXACT_FALLBACK_POINTS:
                        idx = np.sort(rng.choice(xh.shape[0], EXACT_FALLBACK_POINTS, replace=False))
                        xh, yh = xh[idx], yh[idx]
                else:
                    self.theta, self.polished_with = polished, "vfe"
            if xh.shape[0] > gk.SCREEN_POINTS and hyper == "exact":
                self.theta, _ = gk.maximise(lambda t: gk.exact_lml(t, xh, yh), self.theta, 1, rng,
                                            max_iter, polish_evals)
                self.polished_with = "exact"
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

