"""The discrepancy workflow on a real flight: identify a base model on the first part, then
look for missing effects, judged on the held-out rest of the flight.

    python tools/discrepancy_real.py [--log ../shared/data/real/px4_s250aq_2016-12-13.csv.gz]
        [--t0 6 --t1 278.5] [--split 0.55] [--rate-hz 50] [--out DIR]

Default: the PX4 S250AQ flight (MANUAL, airborne 4.1-307.7 s; MANUAL ends at 278.8 s). The
base is the thesis's hybrid model (process models, first-order thrust) fitted by
ground.identify on [t0, t0 + split (t1 - t0)] only; the discrepancy run fits candidates on
the same stretch and judges them on the rest. Prints the report; last line JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ground.discrepancy import report, workflow  # noqa: E402
from ground.discrepancy.simulate import flight_data  # noqa: E402
from ground.flightlog import FlightLog, Series  # noqa: E402

DEFAULT_LOG = ROOT.parent / "shared" / "data" / "real" / "px4_s250aq_2016-12-13.csv.gz"


def crop(log: FlightLog, t0: float, t1: float) -> FlightLog:
    """The log between t0 and t1 (each series cut on its own time base)."""
    series = {}
    for name, s in log.series.items():
        m = (s.t_s >= t0) & (s.t_s <= t1)
        series[name] = Series(s.t_s[m], s.v[m])
    meta = dict(log.meta)
    meta["source"] = f"{log.meta.get('source', 'log')}[{t0:g}-{t1:g} s]"
    meta["airborne_intervals_s"] = [[t0, t1]]
    return FlightLog(series, [], meta)


def fit_base(log: FlightLog, rate_hz: float):
    from ground.identify import FitOptions, fit_hybrid, uniform_from_log

    subs = ("roll", "pitch", "yaw_rate", "thrust")
    opts = FitOptions(methods={s: "pm" for s in subs}, fly={s: "pm" for s in subs}, thrust_pm="fopdt")
    model, summary = fit_hybrid([uniform_from_log(log, rate_hz)], opts, name="px4_s250aq_hybrid",
                                notes=f"fitted by tools/discrepancy_real.py on {log.meta.get('source')}")
    return model, summary


def run(log_path: Path, t0: float, t1: float, split: float, rate_hz: float, out: Path | None):
    from ground.readers import read_log

    log = read_log(log_path)
    tm = t0 + split * (t1 - t0)
    id_log, ho_log = crop(log, t0, tm), crop(log, tm, t1)
    model, summary = fit_base(id_log, rate_hz)
    progress = (lambda m: print(f"[real] {m}", file=sys.stderr, flush=True))
    res = workflow.run(model, model.to_dict(), flight_data(id_log, rate_hz), flight_data(ho_log, rate_hz),
                       progress=progress)
    if out is not None:
        report.write(res, out)
        if res.augmented_doc is not None:
            from models.schema import dump_document

            dump_document(res.augmented_doc, out / "augmented.yaml")
    base_fit = {s: r["pm"]["params"] for s, r in summary.rows.items()}
    return res, base_fit


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--log", type=Path, default=DEFAULT_LOG)
    ap.add_argument("--t0", type=float, default=6.0)
    ap.add_argument("--t1", type=float, default=278.5)
    ap.add_argument("--split", type=float, default=0.55)
    ap.add_argument("--rate-hz", type=float, default=50.0)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if not args.log.is_file():
        print(f"{args.log}: not found", file=sys.stderr)
        return 1
    res, base_fit = run(args.log, args.t0, args.t1, args.split, args.rate_hz, args.out)
    print(f"base (hybrid, fitted on {args.t0:g}-{args.t0 + args.split * (args.t1 - args.t0):.0f} s): "
          + "; ".join(f"{s}: " + ", ".join(f"{k}={v:.4g}" for k, v in p.items() if k != "type")
                      for s, p in base_fit.items()))
    print(report.text(res))
    s = report.summary(res)
    s.pop("localisation_before"), s.pop("localisation_after"), s.pop("rounds")
    s["base_fit"] = base_fit
    print(json.dumps(s, default=lambda x: None if isinstance(x, float) and not np.isfinite(x) else str(x)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
