"""Full-size identification report: the issue's "Must hold" numbers in one run.

    python tools/ident_report.py [--duration-s 60] [--skip-real] [--seed 0]
                                 [--gp-mean auto|zero|arx|pm] [--gp-odd roll,pitch,yaw_rate|none]
                                 [--gp-restarts 2]

1. Synthetic (physics vehicle, 100 Hz): four identification flights + one validation
   flight, noise-free and with motion-capture-level noise; fit PM + GP-NARX + ARX for every
   subsystem; Table I (roll, pitch, yaw rate, thrust RMSE per method) and Table II (ax, ay,
   az) against the thesis's numbers.
2. Real PX4 S250 flight (../shared/data, skipped when absent): identify on the first half
   of the airborne MANUAL segment, validate on the second half; free-run fit % and RMSE per
   method (measured ARX(2,1)+delay reference: ~95 / 82 / 89 %).
Prints readable tables; the LAST line is one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ground.identify import GP_MEANS, THESIS_HYBRID, FitOptions, fit_hybrid, stderr_progress, uniform_from_log
from ground.validate import THESIS, validate
from models.experiment import NoiseSpec, standard_flights

REPO = Path(__file__).resolve().parents[1]
PX4 = REPO.parent / "shared" / "data" / "real" / "px4_s250aq_2016-12-13.csv.gz"


def synthetic(noise: NoiseSpec | None, duration_s: float, seed: int, gp: dict) -> dict:
    flights = standard_flights(duration_s, 100.0, noise, seed)
    ident = [uniform_from_log(f) for k, f in flights.items() if k.startswith("ident_")]
    t0 = time.perf_counter()
    vehicle, summary = fit_hybrid(ident, FitOptions(seed=seed, fly=THESIS_HYBRID, **gp), stderr_progress)
    fit_s = time.perf_counter() - t0
    rep = validate(vehicle, uniform_from_log(flights["validation"]))
    out = rep.to_json()
    out["fit_s"] = fit_s
    out["params"] = {s: summary.rows[s]["pm"]["params"] for s in summary.rows}
    out["gp_config"] = {s: {k: summary.rows[s]["gp"][k] for k in ("sample_time_s", "lags", "delay", "n_train", "mean")}
                        for s in summary.rows if "gp" in summary.rows[s]}
    print(rep.text())
    return out


def real(path: Path, seed: int, gp: dict) -> dict:
    from ground.flight_select import Selection, load

    sel = dict(rate_hz=100.0, modes=("MANUAL",), airborne=True, window_s=(0.0, 278.8))
    a = load([path], Selection(**sel, half="first"))
    b = load([path], Selection(**sel, half="second"))
    t0 = time.perf_counter()
    vehicle, summary = fit_hybrid(a, FitOptions(mass_kg=0.5, seed=seed, fly=THESIS_HYBRID, **gp), stderr_progress)
    fit_s = time.perf_counter() - t0
    rep = validate(vehicle, b)
    print(rep.text())
    out = rep.to_json()
    out["fit_s"] = fit_s
    out["identify_s"] = [float(a[0].t_s[0]), float(a[-1].t_s[-1])]
    out["validate_s"] = [float(b[0].t_s[0]), float(b[-1].t_s[-1])]
    out["params"] = {s: summary.rows[s]["pm"]["params"] for s in summary.rows}
    out["gp_config"] = {s: {k: summary.rows[s]["gp"][k] for k in ("sample_time_s", "lags", "delay", "n_train", "mean")}
                        for s in summary.rows if "gp" in summary.rows[s]}
    out["arx_reference_fit_pct"] = {"roll": 95.0, "pitch": 82.0, "yaw_rate": 89.0}
    return out


def verdicts(res: dict) -> dict:
    t1 = THESIS["table1"]
    v = {}
    for name in ("synthetic_noise_free", "synthetic_mocap_noise"):
        r = res.get(name)
        if not r:
            continue
        ok = all(r["table1"][s]["pm"]["rmse"] <= t1["pm"][s] and r["table1"][s]["gp"]["rmse"] <= t1["gp"][s]
                 for s in ("roll", "pitch", "yaw_rate"))
        ok &= r["table1"]["thrust"]["gp"]["rmse"] <= t1["gp"]["thrust"]
        # the flown hybrid and the all-GP variant (every subsystem a GP-NARX)
        ok &= all(r["table2"][m][a] <= 0.18 for m in ("hybrid", "gp") if m in r["table2"] for a in ("ax", "ay", "az"))
        v[name] = "beats thesis tables" if ok else "FAILS a thesis floor"
    return v


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--skip-real", action="store_true")
    p.add_argument("--gp-mean", choices=("auto", *GP_MEANS), default="pm",
                   help="GP-NARX prior mean (as mavquad fit --gp-mean)")
    p.add_argument("--gp-odd", default=",".join(FitOptions.gp_odd), help="as mavquad fit --gp-odd")
    p.add_argument("--gp-restarts", type=int, default=FitOptions.gp_restarts, help="as mavquad fit --gp-restarts")
    args = p.parse_args(argv)
    gp = {"gp_means": ("zero", "pm") if args.gp_mean == "auto" else (args.gp_mean,),
          "gp_odd": () if args.gp_odd == "none" else tuple(args.gp_odd.split(",")), "gp_restarts": args.gp_restarts}
    res: dict = {"options": gp}
    print("== synthetic, noise-free ==")
    res["synthetic_noise_free"] = synthetic(None, args.duration_s, args.seed, gp)
    print("\n== synthetic, motion-capture noise ==", NoiseSpec.mocap())
    res["synthetic_mocap_noise"] = synthetic(NoiseSpec.mocap(), args.duration_s, args.seed, gp)
    if not args.skip_real and PX4.exists():
        print("\n== real PX4 S250: identify first half of MANUAL, validate second half ==")
        res["px4_real"] = real(PX4, args.seed, gp)
    res["verdict"] = verdicts(res)
    res["thesis"] = THESIS
    print("\n" + "\n".join(f"{k}: {v}" for k, v in res["verdict"].items()))
    print(json.dumps(res, default=lambda o: float(o) if isinstance(o, np.floating) else str(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
