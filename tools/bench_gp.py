"""Benchmark: our GP against scikit-learn's GaussianProcessRegressor on the same NARX data.

Data: the thrust subsystem of the physics vehicle (models.physics_vehicle.PhysicsVehicle,
100 Hz), flown with smoothed random steps of the normalised thrust command (0.30..0.62,
hover 0.45, holds of 0.1..1 s) while roll and pitch references take their own random steps
(+-0.15 rad), started high enough never to touch the ground. Output: collective thrust [N]
with N(0, 0.05 N) measurement noise. NARX regressor x(t) = [T(t-1), T(t-2), u(t-1), u(t-2)].
Identification and validation are separate flights (different seeds).

Per N: fit time and one-step validation RMSE for ours (ExactGP, API defaults) and for
scikit-learn (ConstantKernel * RBF(ARD) + WhiteKernel, normalize_y, its default single
L-BFGS-B run), free-run RMSE of both NARX models over the first 1000 validation samples;
our SparseGP at larger N; one-point predict latency of ours (fast path) and sklearn.
Last line: one JSON object with every figure and the ratios. The goals (speed-up over
scikit-learn, one-point predict latency, sparse fit time) are reported in its `checks`;
exit status 0 whenever the benchmark ran, 1 on a missed goal only with --strict.

    .venv/bin/python tools/bench_gp.py             # full: N = 500, 1000, 2000; sparse 5000, 20000
    .venv/bin/python tools/bench_gp.py --quick     # N = 300, 600; sparse 3000; no sklearn at N > 600
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from models.gp import ExactGP, SparseGP  # noqa: E402
from models.narx import regressors  # noqa: E402
from models.physics_vehicle import PhysicsVehicle  # noqa: E402
from models.vehicle import PilotCommand  # noqa: E402

DT_S = 0.01
NOISE_N = 0.05
LAGS = 2

# Floors from issue 3.
FIT_SPEEDUP_FLOOR = 10.0
RMSE_TOLERANCE = 0.05
SPARSE_20K_FIT_S = 60.0
PREDICT_US_FLOOR = 10.0


def random_steps(n: int, lo: float, hi: float, rng: np.random.Generator) -> np.ndarray:
    out = np.empty(n)
    i = 0
    while i < n:
        hold = int(rng.integers(10, 101))
        out[i: i + hold] = rng.uniform(lo, hi)
        i += hold
    return out


def thrust_flight(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(u thrust_norm (n,), measured thrust [N] (n,)) from one physics-vehicle flight."""
    rng = np.random.default_rng(seed)
    veh = PhysicsVehicle()
    # z0: far above ground, so the thrust excursions never bring it down within n samples.
    veh.reset(veh.state._replace(pos_ned_m=(0.0, 0.0, -1.0e6), rotor_rad_s=()))
    u = random_steps(n, 0.30, 0.62, rng)
    roll = random_steps(n, -0.15, 0.15, rng)
    pitch = random_steps(n, -0.15, 0.15, rng)
    thrust = np.empty(n)
    for t in range(n):
        s = veh.step(PilotCommand(roll[t], pitch[t], 0.0, u[t]), DT_S)
        thrust[t] = s.thrust_n
        if s.on_ground:
            raise RuntimeError("benchmark flight touched the ground")
    return u, thrust + NOISE_N * rng.normal(size=n)


def timed(fn):
    """(result, wall s, CPU s of this process). Both libraries run single-threaded by
    default, so CPU time is the work done, steady even when other jobs share the machine."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def free_run(predict_one, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Free-run a one-step NARX predictor predict_one(x) over u from y[:LAGS]."""
    yh = np.empty(len(u))
    yh[:LAGS] = y[:LAGS]
    for t in range(LAGS, len(u)):
        yh[t] = predict_one(np.array([yh[t - 1], yh[t - 2], u[t - 1], u[t - 2]]))
    return yh


def latency_us(fn, x: np.ndarray, calls: int) -> float:
    """Best of 7 batches of the mean time per call (as timeit advises: the other batches
    measure whatever else the machine was doing)."""
    times = []
    for _ in range(7):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn(x)
        times.append((time.perf_counter() - t0) / calls * 1e6)
    return float(np.min(times))


def sklearn_model(x: np.ndarray, y: np.ndarray, seed: int):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    kernel = ConstantKernel(1.0) * RBF(length_scale=np.ones(x.shape[1])) + WhiteKernel(1e-2)
    return GaussianProcessRegressor(kernel=kernel, normalize_y=True, random_state=seed).fit(x, y)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[500, 1000, 2000],
                    help="N for the exact GP against sklearn")
    ap.add_argument("--sparse-sizes", type=int, nargs="+", default=[5000, 20000])
    ap.add_argument("--inducing", type=int, default=200, help="M of the sparse GP")
    ap.add_argument("--n-val", type=int, default=2000, help="validation samples")
    ap.add_argument("--quick", action="store_true", help="small sizes, for a smoke run")
    ap.add_argument("--no-sklearn", action="store_true", help="skip the anchor (ours only)")
    ap.add_argument("--strict", action="store_true",
                    help="exit 1 when a goal (the 'floors' line) is missed; by default the figures are only "
                         "reported, since timings depend on the machine and its load")
    ap.add_argument("--threads", type=int, default=1,
                    help="BLAS threads for both libraries (1: steady figures on a shared box)")
    args = ap.parse_args(argv)
    if args.quick:
        args.sizes, args.sparse_sizes, args.n_val = [300, 600], [3000], 1000
    try:
        from threadpoolctl import threadpool_limits   # ships with scikit-learn
    except ImportError:
        if not args.no_sklearn:
            print("scikit-learn is not installed: pip install -e '.[bench]' (or --no-sklearn)",
                  file=sys.stderr)
            return 2
        return run(args)
    with threadpool_limits(limits=args.threads):
        return run(args)


def run(args: argparse.Namespace) -> int:

    n_train = max(args.sizes + args.sparse_sizes) + LAGS
    t0 = time.perf_counter()
    u_id, y_id = thrust_flight(n_train, seed=1)
    u_va, y_va = thrust_flight(args.n_val + LAGS, seed=2)
    print(f"data: {n_train} + {args.n_val + LAGS} samples of physics-vehicle thrust at 100 Hz "
          f"({time.perf_counter() - t0:.1f} s to fly)", file=sys.stderr)
    x_all, t_all = regressors(u_id, y_id, LAGS)
    x_va, t_va = regressors(u_va, y_va, LAGS)
    n_free = min(1000, len(u_va))
    result: dict = {"data": {"system": "physics_vehicle thrust", "dt_s": DT_S, "noise_n": NOISE_N,
                             "lags": LAGS, "n_val": int(len(t_va))}, "blas_threads": args.threads,
                    "exact": [], "sparse": []}

    # Warm-up: first calls pay for lazy imports and BLAS start-up; keep that out of both timings.
    ExactGP().fit(x_all[:200], t_all[:200], restarts=1)
    if not args.no_sklearn:
        sklearn_model(x_all[:200], t_all[:200], seed=0)

    rows = []
    ours_latency_model = None
    skl_latency_model = None
    for n in args.sizes:
        x, t = x_all[:n], t_all[:n]
        gp, ours_s, ours_cpu = timed(lambda: ExactGP().fit(x, t))
        ours_rmse = rmse(gp.predict(x_va), t_va)
        ours_free = rmse(free_run(gp.predict_mean_one, u_va[:n_free], y_va[:n_free]), y_va[:n_free])
        rec = {"n": n, "ours_fit_s": ours_s, "ours_fit_cpu_s": ours_cpu, "ours_rmse_n": ours_rmse,
               "ours_free_run_rmse_n": ours_free, "ours_polished_with": gp.polished_with}
        ours_latency_model = gp
        rec["ours_predict_one_us"] = latency_us(gp.predict_mean_one, x_va[len(x_va) // 2].copy(), 20000)
        if not args.no_sklearn:
            skl, skl_s, skl_cpu = timed(lambda: sklearn_model(x, t, seed=0))
            skl_rmse = rmse(skl.predict(x_va), t_va)
            skl_free = rmse(free_run(lambda v: float(skl.predict(v[None, :])[0]), u_va[:n_free],
                                     y_va[:n_free]), y_va[:n_free])
            rec.update(sklearn_fit_s=skl_s, sklearn_fit_cpu_s=skl_cpu, sklearn_rmse_n=skl_rmse,
                       sklearn_free_run_rmse_n=skl_free, fit_speedup=skl_s / ours_s,
                       fit_speedup_cpu=skl_cpu / ours_cpu, rmse_ratio=ours_rmse / skl_rmse,
                       free_run_rmse_ratio=ours_free / skl_free)
            skl_latency_model = skl
        print(f"  N={n}: ours {ours_s:.2f} s" + (f", sklearn {rec['sklearn_fit_s']:.2f} s"
                                                 if "sklearn_fit_s" in rec else ""), file=sys.stderr)
        result["exact"].append(rec)
        rows.append(rec)

    for n in args.sparse_sizes:
        x, t = x_all[:n], t_all[:n]
        sp, sp_s, sp_cpu = timed(lambda: SparseGP(n_inducing=args.inducing, method="fitc").fit(x, t))
        rec = {"n": n, "m": args.inducing, "method": "fitc", "fit_s": sp_s, "fit_cpu_s": sp_cpu,
               "polished_with": sp.polished_with,
               "rmse_n": rmse(sp.predict(x_va), t_va),
               "free_run_rmse_n": rmse(free_run(sp.predict_mean_one, u_va[:n_free], y_va[:n_free]),
                                       y_va[:n_free])}
        result["sparse"].append(rec)
        print(f"  sparse N={n}: {sp_s:.2f} s", file=sys.stderr)
        sparse_model = sp

    xq = x_va[len(x_va) // 2].copy()
    lat = {}
    if ours_latency_model is not None:
        lat["ours_exact_n"] = int(ours_latency_model.inputs.shape[0])
        lat["ours_exact_us"] = latency_us(ours_latency_model.predict_mean_one, xq, 20000)
    if args.sparse_sizes:
        lat["ours_sparse_m"] = args.inducing
        lat["ours_sparse_us"] = latency_us(sparse_model.predict_mean_one, xq, 20000)
    if skl_latency_model is not None:
        lat["sklearn_n"] = int(skl_latency_model.X_train_.shape[0])
        lat["sklearn_us"] = latency_us(lambda v: skl_latency_model.predict(v[None, :]), xq, 500)
        lat["latency_ratio_exact"] = lat["sklearn_us"] / lat["ours_exact_us"]
    result["predict_one"] = lat

    # -- floors --------------------------------------------------------------------
    checks = {}
    with_skl = [r for r in rows if "fit_speedup" in r]
    if with_skl:
        checks["fit_speedup_min"] = min(r["fit_speedup"] for r in with_skl)
        checks["fit_speedup_cpu_min"] = min(r["fit_speedup_cpu"] for r in with_skl)
        checks["rmse_ratio_max"] = max(r["rmse_ratio"] for r in with_skl)
        checks["fit_speedup_ok"] = checks["fit_speedup_min"] >= FIT_SPEEDUP_FLOOR
        checks["rmse_ok"] = checks["rmse_ratio_max"] <= 1.0 + RMSE_TOLERANCE
    big = [r for r in result["sparse"] if r["n"] >= 20000]
    if big:
        checks["sparse_20k_fit_s"] = big[0]["fit_s"]
        checks["sparse_20k_ok"] = big[0]["fit_s"] <= SPARSE_20K_FIT_S
    fast = [r["ours_predict_one_us"] for r in rows] + ([lat["ours_sparse_us"]] if "ours_sparse_us" in lat else [])
    if fast:
        checks["predict_one_us_max"] = max(fast)
        checks["predict_one_ok"] = max(fast) <= PREDICT_US_FLOOR
    if "ours_sparse_us" in lat:
        checks["predict_one_sparse_ok"] = lat["ours_sparse_us"] <= PREDICT_US_FLOOR
    result["checks"] = checks

    # -- table ---------------------------------------------------------------------
    print("GP benchmark: NARX thrust model of the physics vehicle "
          f"(x = [T(t-1), T(t-2), u(t-1), u(t-2)], noise {NOISE_N} N, {len(t_va)} validation samples)")
    print(f"{'N':>6} {'ours s':>8} {'skl s':>8} {'speedup':>8} {'ours cpu':>9} {'skl cpu':>8} "
          f"{'x cpu':>6} {'ours RMSE':>10} {'skl RMSE':>9} {'ratio':>6} {'ours free':>10} {'skl free':>9}")
    for r in rows:
        f = lambda k, fmt: format(r[k], fmt) if k in r else "-"
        print(f"{r['n']:>6} {r['ours_fit_s']:>8.3f} {f('sklearn_fit_s', '.2f'):>8} {f('fit_speedup', '.1f'):>8} "
              f"{r['ours_fit_cpu_s']:>9.3f} {f('sklearn_fit_cpu_s', '.2f'):>8} {f('fit_speedup_cpu', '.1f'):>6} "
              f"{r['ours_rmse_n']:>10.4f} {f('sklearn_rmse_n', '.4f'):>9} {f('rmse_ratio', '.3f'):>6} "
              f"{r['ours_free_run_rmse_n']:>10.4f} {f('sklearn_free_run_rmse_n', '.4f'):>9}")
    print("(s: wall-clock fit time; cpu: this process's CPU time; RMSE: one-step on the validation "
          "flight, N; free: free-run RMSE over its first 1000 samples, N)")
    for r in result["sparse"]:
        print(f"{r['n']:>6} sparse FITC M={r['m']}: fit {r['fit_s']:.2f} s ({r['fit_cpu_s']:.2f} s cpu), "
              f"RMSE {r['rmse_n']:.4f} N, "
              f"free-run {r['free_run_rmse_n']:.4f} N")
    print("one-point predict, ours (fast path) by exact N: " + ", ".join(
        f"{r['n']}: {r['ours_predict_one_us']:.2f} us" for r in rows))
    print("one-point predict: " + ", ".join(
        f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in lat.items()))
    print("floors: " + ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                                 for k, v in checks.items()))
    print(json.dumps(result, sort_keys=True, default=lambda v: v if not isinstance(v, np.generic) else v.item()))
    missed = [k for k, v in checks.items() if k.endswith("_ok") and not v]
    if missed:
        print(f"bench_gp: goals missed on this machine: {', '.join(missed)}", file=sys.stderr)
    return 1 if args.strict and missed else 0


if __name__ == "__main__":
    raise SystemExit(main())
