"""Sparse GP with M inducing inputs Z: FITC or VFE (Titsias) approximations, O(N M^2) fit.

With Kuu = C(Z, Z), Kuf = C(Z, X), Q = Kfu Kuu^-1 Kuf:
  FITC: y ~ N(0, Q + diag(Kff - Q) + v0 I);
  VFE:  y ~ N(0, Q + v0 I), objective minus tr(Kff - Q) / (2 v0).
Both give the posterior mean k(x*, Z)^T alpha_u, alpha_u = A^-1 Kuf L^-1 y with
A = Kuu + Kuf L^-1 Kfu, L = diag(Lambda) the diagonal covariance above, and the variance
k** - k*^T (Kuu^-1 - A^-1) k* + v0. With Z = X (M = N) both equal the exact GP.

Computed the stable way: Lc = chol(Kuu), V = Lc^-1 Kuf, B = I + V Lambda^-1 V^T = Lc^-1 A Lc^-T,
LB = chol(B).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import linalg

from models import gp_kernel as gk
from models.gp_base import GPBase, float_matrix
from models.schema import Fields

METHODS = ("fitc", "vfe")


def kmeanspp(z: np.ndarray, m: int, rng: np.random.Generator, lloyd_iters: int = 5) -> np.ndarray:
    """m centres of the rows of z: k-means++ seeding (D^2 sampling), then a few Lloyd steps.

    Distances are plain Euclidean in the coordinates given; pass w-scaled inputs so that the
    centres spread along the directions the kernel is sensitive to."""
    n = z.shape[0]
    centres = np.empty((m, z.shape[1]))
    i = int(rng.integers(n))
    centres[0] = z[i]
    d2 = ((z - z[i]) ** 2).sum(1)
    for j in range(1, m):
        tot = d2.sum()
        i = int(rng.integers(n)) if not tot > 0.0 else int(rng.choice(n, p=d2 / tot))
        centres[j] = z[i]
        np.minimum(d2, ((z - z[i]) ** 2).sum(1), out=d2)
    ones = np.ones(z.shape[1])
    for _ in range(lloyd_iters):
        lab = np.argmin(gk.sq_dist(z, centres, ones), axis=1)
        counts = np.bincount(lab, minlength=m)
        sums = np.zeros_like(centres)
        np.add.at(sums, lab, z)
        keep = counts > 0                         # an empty cluster keeps its centre
        centres[keep] = sums[keep] / counts[keep, None]
    return centres


class _Terms:
    """The factorisation of one (theta, Z, X, y): everything value, gradient and posterior use."""

    def __init__(self, theta: np.ndarray, zs: np.ndarray, xs: np.ndarray, ys: np.ndarray, method: str):
        n = xs.shape[0]
        self.h = h = gk.unpack(theta, xs.shape[1])
        self.kuu = gk.se(zs, zs, h.w, h.v1)
        self.kuf = gk.se(zs, xs, h.w, h.v1)
        self.lc = gk.cholesky_jitter(self.kuu)
        self.v = linalg.solve_triangular(self.lc, self.kuf, lower=True, check_finite=False)
        self.qdiag = np.einsum("ij,ij->j", self.v, self.v)
        if method == "fitc":
            lam = np.maximum(h.v1 - self.qdiag, 0.0) + h.v0
        else:
            lam = np.full(n, h.v0)
        self.lam = lam
        self.vl = self.v / lam
        b = self.vl @ self.v.T
        b.flat[:: b.shape[0] + 1] += 1.0
        self.b = b
        self.lb = gk.cholesky_jitter(b)
        self.c = linalg.solve_triangular(self.lb, self.vl @ ys, lower=True, check_finite=False)
        quad = float(ys @ (ys / lam)) - float(self.c @ self.c)
        logdet = float(np.sum(np.log(lam))) + 2.0 * float(np.sum(np.log(np.diag(self.lb))))
        value = -0.5 * quad - 0.5 * logdet - 0.5 * n * gk.LOG_2PI
        if method == "vfe":
            value -= 0.5 * float(np.sum(h.v1 - self.qdiag)) / h.v0
        self.value = value

    def alpha_u(self) -> np.ndarray:
        """Kuu^-1-side weights: mean(x*) = k(x*, Z)^T alpha_u."""
        t = linalg.solve_triangular(self.lb, self.c, lower=True, trans="T", check_finite=False)
        return linalg.solve_triangular(self.lc, t, lower=True, trans="T", check_finite=False)

    def gradient(self, theta: np.ndarray, zs: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                 method: str) -> np.ndarray:
        """dF/dtheta by the chain rule through Kuu, Kuf and the diagonal.

        With Gamma = (b b^T - Sigma^-1)/2, b = Sigma^-1 y, P = Kuu^-1 Kuf, the Gaussian part is
        dF = tr(Gamma dSigma); dQ = dKfu P + P^T dKuf - P^T dKuu P gives
        dF/dKuf = 2 P Gamma, dF/dKuu = -P Gamma P^T. FITC's diagonal subtracts the same with
        Gamma -> diag(Gamma); VFE's trace term adds dQ / (2 v0). Only M x N products appear."""
        h, lc, lb, lam = self.h, self.lc, self.lb, self.lam
        n = xs.shape[0]
        tri = dict(lower=True, check_finite=False)
        # beta = Sigma^-1 y = y/lam - Lambda^-1 V^T B^-1 V Lambda^-1 y
        t = linalg.solve_triangular(lb, self.c, trans="T", **tri)
        beta = (ys - self.v.T @ t) / lam
        m = zs.shape[0]
        # B = I + V Lambda^-1 V^T has eigenvalues >= 1, so its explicit inverse factor is safe
        # (and a matrix product is ~2x faster than a triangular solve); Kuu's is not: Lc is
        # only ever solved with, as Kuu is often nearly singular (long length scales).
        lbinv = linalg.solve_triangular(lb, np.eye(m), **tri)
        lbvl = lbinv @ self.vl                                                 # LB^-1 V Lambda^-1
        binv_vl = lbinv.T @ lbvl                                               # B^-1 V Lambda^-1
        p_both = linalg.solve_triangular(lc, np.hstack([self.v, binv_vl]), trans="T", **tri)
        p, p_sinv = p_both[:, :n], p_both[:, n:]                               # Kuu^-1 Kuf, P Sigma^-1
        sinv_diag = 1.0 / lam - np.einsum("ij,ij->j", lbvl, lbvl)
        gamma = 0.5 * (beta * beta - sinv_diag)
        pb = p @ beta
        p_gamma = 0.5 * (np.outer(pb, beta) - p_sinv)                          # P Gamma
        # P Gamma P^T = 1/2 (P b)(P b)^T - 1/2 Lc^-T (I - B^-1) Lc^-1
        binv = lbinv.T @ lbinv
        lcinv = linalg.solve_triangular(lc, np.eye(m), **tri)
        pgp = 0.5 * np.outer(pb, pb) - 0.5 * lcinv.T @ (np.eye(m) - binv) @ lcinv
        g_uf = 2.0 * p_gamma
        g_uu = -pgp
        if method == "fitc":
            pg = p * gamma
            g_uf -= 2.0 * pg
            g_uu += pg @ p.T
            g_diag = float(gamma.sum())           # dF / d Kff_ii summed (all Kff_ii = v1)
        else:
            g_uf += p / h.v0
            g_uu -= (p @ p.T) / (2.0 * h.v0)
            g_diag = -0.5 * n / h.v0
        hu = g_uu * self.kuu
        hf = g_uf * self.kuf
        g_v1 = float(hu.sum() + hf.sum()) + g_diag * h.v1
        g_v0 = float(gamma.sum()) * h.v0
        if method == "vfe":
            g_v0 += 0.5 * float(np.sum(h.v1 - self.qdiag)) / h.v0
        # sum_pq H_pq (a_pd - b_qd)^2 = a_d^2 . H 1 + b_d^2 . H^T 1 - 2 a_d^T H b_d
        s_d = ((zs * zs).T @ hu.sum(1) + (zs * zs).T @ hu.sum(0) - 2.0 * np.einsum("pd,pd->d", zs, hu @ zs)
               + (zs * zs).T @ hf.sum(1) + (xs * xs).T @ hf.sum(0) - 2.0 * np.einsum("pd,pd->d", zs, hf @ xs))
        g_w = -0.5 * h.w * s_d
        if theta.size - 2 == 1:
            g_w = np.array([g_w.sum()])
        return np.concatenate([g_w, [g_v0, g_v1]])


def objective(theta: np.ndarray, zs: np.ndarray, xs: np.ndarray, ys: np.ndarray,
              method: str) -> tuple[float, np.ndarray]:
    """(F, dF/dtheta): FITC log marginal likelihood or VFE bound, standardised data."""
    terms = _Terms(theta, zs, xs, ys, method)
    return terms.value, terms.gradient(theta, zs, xs, ys, method)


def inducing_for(theta: np.ndarray, xs: np.ndarray, m: int, rng: np.random.Generator) -> np.ndarray:
    """m inducing inputs (standardised units): k-means++ in the metric of theta's kernel,
    so they spread along the inputs the kernel is sensitive to; all of xs when m >= N."""
    if m >= xs.shape[0]:
        return xs.copy()
    sw = np.sqrt(gk.unpack(theta, xs.shape[1]).w)
    return kmeanspp(xs * sw, m, rng) / sw


def polish(theta: np.ndarray, zs: np.ndarray, xs: np.ndarray, ys: np.ndarray, method: str,
           rng: np.random.Generator, max_iter: int, max_evals: int | None) -> np.ndarray:
    """One L-BFGS-B run of the sparse objective from theta, inducing inputs held fixed."""
    theta, _ = gk.maximise(lambda t: objective(t, zs, xs, ys, method), theta, 1, rng, max_iter, max_evals)
    return theta


# Inducing inputs of the VFE bound that polishes hyperparameters on all N points (the
# default of both GPs): on the benchmark's NARX data 64 reach the exact likelihood's optimum
# to within a nat, at O(N 64^2) per evaluation.
POLISH_INDUCING = 64
# The VFE bound is used only where it is tight: the prior variance the inducing inputs miss,
# mean(Kff - Qff), at most this fraction of the noise variance v0. (A loose bound prefers
# "everything is noise": on a wiggly 5-input function with 64 inducing inputs the ratio is
# ~400 and the bound's optimum is the trivial one; on near-linear NARX data it is ~1e-8.)
VFE_TIGHT = 0.1
# Evaluation cap of the sparse model's own objective when it replaces a loose VFE polish
# automatically (each is O(N M^2): ~0.4 s at N = 20000, M = 200).
FALLBACK_EVALS = 40


def vfe_gap(theta: np.ndarray, zs: np.ndarray, xs: np.ndarray) -> float:
    """mean(Kff_ii - Qff_ii) / v0: how much of the prior the inducing inputs zs miss."""
    h = gk.unpack(theta, xs.shape[1])
    lc = gk.cholesky_jitter(gk.se(zs, zs, h.w, h.v1))
    v = linalg.solve_triangular(lc, gk.se(zs, xs, h.w, h.v1), lower=True, check_finite=False)
    return float(np.mean(h.v1 - np.einsum("ij,ij->j", v, v))) / h.v0


def vfe_polish(theta: np.ndarray, xs: np.ndarray, ys: np.ndarray, rng: np.random.Generator,
               max_iter: int, max_evals: int | None, m: int = POLISH_INDUCING) -> np.ndarray | None:
    """Polish theta on all points with the VFE bound over m k-means++ inducing inputs, or
    None where the bound is not tight (VFE_TIGHT) at the start or at the result: then the
    caller polishes with a likelihood that is exact (or its own sparse one)."""
    zs = inducing_for(theta, xs, m, rng)
    if vfe_gap(theta, zs, xs) > VFE_TIGHT:
        return None
    theta = polish(theta, zs, xs, ys, "vfe", rng, max_iter, max_evals)
    return theta if vfe_gap(theta, zs, xs) <= VFE_TIGHT else None


class SparseGP(GPBase):
    """Inducing-point GP for N above a few thousand; same interface as ExactGP.

    fit(): restarts screened on the exact likelihood of 128 random points, polished on all
    N (hyper="vfe", default: the VFE bound with 64 k-means++ inducing inputs, as ExactGP,
    where that bound is tight, else as "sparse"; hyper="sparse": this model's own
    objective, FITC likelihood or VFE bound with its own M inducing inputs; hyper="screen":
    no polish); then M inducing inputs by k-means++ in the kernel's metric (or given) and
    the sparse posterior on all points. `polished_with` says which objective was used.
    """

    TYPE = "sparse"

    def __init__(self, n_inducing: int = 200, method: str = "fitc", ard: bool = True):
        super().__init__(ard)
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if n_inducing < 1:
            raise ValueError("n_inducing must be >= 1")
        self.n_inducing = int(n_inducing)
        self.method = method
        self._b_matrix: np.ndarray | None = None

    def fit(self, x: Any, y: Any, restarts: int = 3, rng: np.random.Generator | None = None,
            max_iter: int = 200, hyper: str = "vfe", polish_evals: int | None = None,
            theta: Any = None, inducing_inputs: Any = None, odd: bool = False) -> "SparseGP":
        """Fit on X (N, D), y (N,).

        polish_evals caps the evaluations of the polish (None: to convergence). theta (log
        space) fixes the hyperparameters and skips the search. inducing_inputs (M, D, raw
        units) fixes Z; with M >= N and no Z given, Z = X. odd: the data are symmetric about
        their mean (models.narx odd_about), so the chosen inducing inputs are M // 2 and
        their mirrors, which keeps the approximate posterior mean odd as well."""
        if hyper not in ("vfe", "sparse", "screen"):
            raise ValueError(f"hyper must be 'vfe', 'sparse' or 'screen', got {hyper!r}")
        x, y, xs, ys, rng = self._start_fit(x, y, rng)
        if theta is not None:
            self.theta = self._check_theta(theta, x.shape[1])
        else:
            self.theta = self._screen(xs, ys, restarts, rng, max_iter)
            self.polished_with = "screen"
            if hyper == "vfe" and x.shape[0] > gk.SCREEN_POINTS:
                polished = vfe_polish(self.theta, xs, ys, rng, max_iter, polish_evals)
                if polished is None:          # bound too loose here: the model's own
                    hyper = "sparse"          # objective, O(N M^2) per step, capped
                    polish_evals = polish_evals or FALLBACK_EVALS
                else:
                    self.theta, self.polished_with = polished, "vfe"
        if inducing_inputs is not None:
            z_raw = np.array(inducing_inputs, dtype=float).reshape(-1, x.shape[1])
        elif self.n_inducing >= x.shape[0]:
            z_raw = x.copy()               # exactly the training inputs: M = N equals exact
        else:
            if odd:
                half = inducing_for(self.theta, xs, max(self.n_inducing // 2, 1), rng)
                z_std = np.vstack([half, -half])
            else:
                z_std = inducing_for(self.theta, xs, self.n_inducing, rng)
            z_raw = z_std * self.scaler.x_scale + self.scaler.x_mean
        self.inputs = z_raw
        zs = self.scaler.x(z_raw)          # what _build_cache derives: one source of truth
        if theta is None and hyper == "sparse":
            self.theta = polish(self.theta, zs, xs, ys, self.method, rng, max_iter, polish_evals)
            self.polished_with = self.method
        terms = _Terms(self.theta, zs, xs, ys, self.method)
        self.alpha = terms.alpha_u()
        self._b_matrix = terms.b
        self._build_cache()
        self._var_cache = (terms.lc, terms.lb)
        return self

    def log_marginal_likelihood(self, theta: Any) -> tuple[float, np.ndarray]:
        """(F, dF/dtheta): the FITC marginal likelihood or the VFE bound, on the last fit's
        standardised data and inducing inputs; theta in log space [log w.., log v0, log v1]."""
        if self._train is None:
            raise RuntimeError("log_marginal_likelihood needs the training data of a fit()")
        return objective(np.asarray(theta, dtype=float), self.scaler.x(self.inputs), *self._train,
                         self.method)

    def _explained(self, ks: np.ndarray) -> np.ndarray:
        # k*^T (Kuu^-1 - A^-1) k* = |Lc^-1 k*|^2 - |LB^-1 Lc^-1 k*|^2
        if self._var_cache is None:
            lc = gk.cholesky_jitter(gk.se(self._zs, self._zs, self._h.w, self._h.v1))
            self._var_cache = (lc, gk.cholesky_jitter(self._b_matrix))
        lc, lb = self._var_cache
        a = linalg.solve_triangular(lc, ks.T, lower=True, check_finite=False)
        b = linalg.solve_triangular(lb, a, lower=True, check_finite=False)
        return np.einsum("ij,ij->j", a, a) - np.einsum("ij,ij->j", b, b)

    def to_dict(self) -> dict[str, Any]:
        """YAML-safe form: the shared keys plus method and B = I + V Lambda^-1 V^T (M x M),
        which the variance needs and which cannot be rebuilt without the training data."""
        d = self._base_dict()
        d["method"] = self.method
        d["b_matrix"] = self._b_matrix.tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "<dict>", prefix: str = "") -> "SparseGP":
        f = Fields(d, source, prefix)
        method = f.get_str("method", choices=METHODS)
        gp = cls(n_inducing=1, method=method)
        gp._load_base(f)
        gp.n_inducing = gp.inputs.shape[0]
        m = gp.n_inducing
        gp._b_matrix = float_matrix(f, "b_matrix", m, rows=m)
        f.done()
        gp._build_cache()
        return gp

