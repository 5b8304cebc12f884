"""`mavquad mocap MARKERS.csv --layout markers.yaml`: marker tracks -> pose per frame."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ground.cli import CliError
from ground.mocap import solve_file


def add_arguments(p) -> None:
    p.add_argument("markers", help="marker tracks (CSV/TSV: time, then x, y, z per marker; empty/NaN = occluded)")
    p.add_argument("--layout", required=True, help="YAML marker layout (kind mocap_layout)")
    p.add_argument("--out", help="write poses as CSV (readable by every mavquad command)")
    p.add_argument("--smooth", action="store_true",
                   help="add velocity and acceleration from the Kalman + RTS smoother")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def summary(track) -> dict:
    ok = track.valid
    r = track.residual_m[ok] * 1e3
    hist = {str(k): int(c) for k, c in zip(*np.unique(track.n_visible, return_counts=True))}
    return {"frames": int(track.t_s.size), "poses": int(ok.sum()),
            "duration_s": float(track.t_s[-1] - track.t_s[0]) if track.t_s.size > 1 else 0.0,
            "markers_visible": hist, "reflections_fixed": int(track.reflection_fixed.sum()),
            "residual_mm": {"median": float(np.median(r)), "p95": float(np.percentile(r, 95)),
                            "max": float(r.max())} if r.size else None}


def run(args) -> int:
    if not Path(args.markers).is_file():
        raise CliError(f"{args.markers}: no such file")
    track = solve_file(args.markers, args.layout)
    info = summary(track)
    if args.out:
        out = Path(args.out)
        if out.exists() and not args.force:
            raise CliError(f"{out} exists; refusing to overwrite it (use --force)")
        _write(track, out, args.smooth)
        info["out"] = str(out)
    if args.json:
        print(json.dumps(info))
    else:
        res = info["residual_mm"]
        print(f"{args.markers}: {info['poses']}/{info['frames']} frames posed over {info['duration_s']:.2f} s; "
              f"markers visible {info['markers_visible']}; reflections fixed {info['reflections_fixed']}; "
              + (f"residual median {res['median']:.2f} mm, p95 {res['p95']:.2f} mm, max {res['max']:.2f} mm"
                 if res else "no poses"))
    return 0


def _write(track, out: Path, smooth: bool) -> None:
    cols = {"x_ned_m": track.pos_ned_m[:, 0], "y_ned_m": track.pos_ned_m[:, 1], "z_ned_m": track.pos_ned_m[:, 2],
            "roll_rad": track.euler_rad[:, 0], "pitch_rad": track.euler_rad[:, 1], "yaw_rad": track.euler_rad[:, 2]}
    if smooth:
        from ground.smoother import NoiseModel, smooth_positions

        ok = track.valid
        res = np.median(track.residual_m[ok]) if ok.any() else 1e-3
        r = smooth_positions(track.t_s, track.pos_ned_m, NoiseModel(position_sd_m=max(float(res), 1e-4)))
        for k, ax in enumerate("xyz"):
            cols[f"v{ax}_ned_m_s"], cols[f"a{ax}_ned_m_s2"] = r.vel_ned_m_s[:, k], r.acc_ned_m_s2[:, k]
        print(f"smoother: {r.describe()}", file=sys.stderr)
    cols["residual_m"], cols["markers_visible"] = track.residual_m, track.n_visible.astype(float)
    names = list(cols)
    with open(out, "w", encoding="utf-8") as f:
        f.write(",".join(["time_s", *names, "mode", "armed", "airborne"]) + "\n")
        for i in range(track.t_s.size):
            cells = ["" if not np.isfinite(cols[n][i]) else f"{cols[n][i]:.9g}" for n in names]
            f.write(f"{track.t_s[i]:.6f}," + ",".join(cells) + ",,,\n")
