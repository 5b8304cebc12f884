"""`mavquad discrepancy`: find where a model and a flight disagree, name the missing physical
effect(s), write the augmented model and a report showing the gap shrink on held-out data."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from ground.cli import CliError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, help="model YAML (physics, hybrid or augmented)")
    p.add_argument("--flight", required=True, help="identification flight (tlog, ULog, DataFlash, CSV, NPZ)")
    p.add_argument("--holdout", help="held-out flight; unset: the last 30%% of --flight (a time block)")
    p.add_argument("--out", required=True, help="output directory (augmented.yaml, report.txt/json, PNGs)")
    p.add_argument("--column-map", help="CSV column map (path or shipped name) for CSV logs")
    p.add_argument("--rate-hz", type=float, help="resampling rate [Hz]; unset: the log's own rate if uniform, else 50")
    p.add_argument("--window-s", type=float, default=1.0,
                   help="re-anchor the model's position, velocity and heading every this many seconds (0: free run)")
    p.add_argument("--max-effects", type=int, default=3, help="greedy forward selection stops after this many")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--json", action="store_true", help="print the JSON summary instead of the text report")


def _load(path: str, column_map, rate_hz):
    from ground.discrepancy.simulate import flight_data
    from ground.flightlog import MissingSignals
    from ground.readers import UnknownFormat, read_log

    try:
        log = read_log(path, column_map)
        return flight_data(log, rate_hz)
    except (FileNotFoundError, UnknownFormat, MissingSignals) as e:
        raise CliError(str(e)) from None


def run(args: argparse.Namespace) -> int:
    import yaml

    from ground.discrepancy import report, workflow
    from models.loader import load_model
    from models.schema import dump_document

    try:
        model = load_model(args.model)
        doc = yaml.safe_load(Path(args.model).read_text())
    except FileNotFoundError as e:
        raise CliError(f"{args.model}: no such file") from e
    if not hasattr(model, "with_effects"):
        raise CliError(f"{args.model}: a {doc.get('kind')} model cannot take effects (no with_effects)")
    progress = (lambda m: print(f"[discrepancy] {m}", file=sys.stderr, flush=True))
    progress(f"reading {args.flight}")
    id_data = _load(args.flight, args.column_map, args.rate_hz)
    ho_data = _load(args.holdout, args.column_map, args.rate_hz) if args.holdout else None
    window = args.window_s if args.window_s > 0 else math.inf
    res = workflow.run(model, doc, id_data, ho_data, window_s=window, max_effects=args.max_effects,
                       progress=progress)
    out = Path(args.out)
    paths = report.write(res, out, plots=not args.no_plots)
    if res.augmented_doc is not None:
        aug = out / "augmented.yaml"
        dump_document(res.augmented_doc, aug)
        paths["augmented_model"] = str(aug)
    summary = report.summary(res)
    summary["files"] = paths
    if args.json:
        print(json.dumps(summary, allow_nan=False, default=str))
    else:
        print(report.text(res))
        print("wrote: " + ", ".join(paths.values()))
    return 0
