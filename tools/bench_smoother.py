"""Smoother accuracy on synthetic mocap trajectories: KF + RTS vs Savitzky–Golay vs finite
differences (velocity and acceleration RMSE against the analytic truth), plus run time.

The anchor is Savitzky–Golay with a fixed 0.25 s window; ratios are anchor RMSE / ours.

    python tools/bench_smoother.py [--seeds 5] [--noise-mm 1] [--accel-sd 0.2]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> int:
    from ground.smoother import compare_on_synthetic

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--noise-mm", type=float, default=1.0, help="position noise σ per axis [mm]")
    ap.add_argument("--accel-sd", type=float, default=0.2, help="accelerometer noise σ [m/s²] for the fused case")
    args = ap.parse_args(argv)
    cases = {"positions": None, "positions+accelerometer": args.accel_sd}
    result: dict = {"seeds": args.seeds, "position_sd_m": args.noise_mm * 1e-3, "duration_s": 20.0, "rate_hz": 100.0}
    print(f"{'case':26s} {'method':22s} {'vel RMSE m/s':>13s} {'acc RMSE m/s²':>14s}")
    for case, acc_sd in cases.items():
        runs, t0 = [], time.perf_counter()
        for seed in range(args.seeds):
            runs.append(compare_on_synthetic(np.random.default_rng(seed), args.noise_mm * 1e-3, accel_sd_m_s2=acc_sd))
        dt = (time.perf_counter() - t0) / args.seeds
        out = {}
        for method in ("kf_rts", "savgol", "savgol_oracle_window", "finite_diff"):
            v = float(np.mean([r["vel_rmse_m_s"][method] for r in runs]))
            a = float(np.mean([r["acc_rmse_m_s2"][method] for r in runs]))
            out[method] = {"vel_rmse_m_s": v, "acc_rmse_m_s2": a}
            print(f"{case:26s} {method:22s} {v:13.4f} {a:14.4f}")
        out["ratio_vel_fd_over_kf"] = out["finite_diff"]["vel_rmse_m_s"] / out["kf_rts"]["vel_rmse_m_s"]
        out["ratio_acc_fd_over_kf"] = out["finite_diff"]["acc_rmse_m_s2"] / out["kf_rts"]["acc_rmse_m_s2"]
        out["ratio_vel_savgol_over_kf"] = out["savgol"]["vel_rmse_m_s"] / out["kf_rts"]["vel_rmse_m_s"]
        out["ratio_acc_savgol_over_kf"] = out["savgol"]["acc_rmse_m_s2"] / out["kf_rts"]["acc_rmse_m_s2"]
        out["seconds_per_20s_flight"] = dt
        out["noise_model"] = runs[0]["noise_model"]
        result[case] = out
        print(f"{'':26s} finite-diff/KF: vel {out['ratio_vel_fd_over_kf']:.1f}x, acc {out['ratio_acc_fd_over_kf']:.1f}x;"
              f" SG/KF: vel {out['ratio_vel_savgol_over_kf']:.2f}x, acc {out['ratio_acc_savgol_over_kf']:.2f}x;"
              f" {dt:.2f} s per flight (all three methods)")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
