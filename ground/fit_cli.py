"""`mavquad fit FLIGHTS... --out model.yaml`: identify a hybrid model from flight logs.

Each subsystem (roll, pitch, yaw rate, thrust) gets a process model (FOPDT; static gain for
thrust), a GP-NARX, or both (`--roll pm|gp|both`, ...); `--fly SUB=pm|gp|auto` picks what the
emulator flies when both are kept (default auto: the one with the lower free-run RMSE; the
thesis's hybrid, PM attitude + GP thrust, is `--fly thrust=gp`).
An ARX(2,1)+delay baseline is always fitted and stored for validate to report.
GP-NARX: by default on top of the process model (`--gp-mean pm`) and, for roll, pitch and yaw
rate, odd about the trim (`--gp-odd`); see ground.identify.fit_gp and models.narx.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace

from ground import quality
from ground.cli import CliError
from ground.flight_select import FlightError, load_flights
from ground.flightlog import MissingSignals
from ground.input_options import InputError, InputOptions, add_input_arguments, input_options_from_args
from ground.identify import (BUNDLED_BASE, GP_MEANS, INPUT, OUTPUT, SUBSYSTEMS, FitOptions, fit_hybrid, json_safe,
                             no_progress, stderr_progress)
from models.hybrid import HybridVehicle
from models.schema import dump_document


def load_or_fail(paths, opts: InputOptions):
    """load_flights, with a failure as a CliError (one line, names the file)."""
    try:
        return load_flights(paths, opts)
    except (FlightError, MissingSignals) as e:
        raise CliError(str(e)) from None


def input_options_or_fail(args: argparse.Namespace, prefix: str = "", base: InputOptions | None = None) -> InputOptions:
    try:
        return input_options_from_args(args, prefix, base)
    except InputError as e:
        raise CliError(str(e)) from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("flights", nargs="+", metavar="FLIGHT",
                   help="flight logs: NPZ (mavquad), or any format ground.readers reads (tlog, ULog, .bin, CSV)")
    p.add_argument("--out", required=True, help="model YAML to write")
    for sub in SUBSYSTEMS:
        p.add_argument(f"--{sub.replace('_', '-')}", dest=f"m_{sub}", choices=("pm", "gp", "both", "none"),
                       default="both", help=f"method(s) for {sub}; none: do not fit it, keep it from --base")
    p.add_argument("--base", default=BUNDLED_BASE, metavar="FILE",
                   help="hybrid model YAML giving the subsystems not fitted (--SUB none, or the log lacks their "
                        "signals, or no fit beats the trivial predictors); 'none' for a pass-through "
                        "(attitude = reference, thrust = 2 m g x command); default: the bundled "
                        "models/data/hybrid_default.yaml")
    p.add_argument("--fly", action="append", default=[], metavar="SUB=METHOD",
                   help="what the model flies when both are fitted: pm, gp, or auto (default: the one with the "
                        "lower free-run RMSE; the thesis's hybrid is --fly thrust=gp with pm elsewhere)")
    p.add_argument("--thrust-pm", choices=("static", "fopdt"), default="static",
                   help="process model for thrust (the thesis: static gain)")
    p.add_argument("--gp-n-max", type=int, default=1000, help="exact-GP training rows (thinned evenly in time)")
    p.add_argument("--gp-sparse", type=int, default=None, metavar="M",
                   help="use a sparse GP with M inducing points on every row instead")
    p.add_argument("--gp-restarts", type=int, default=2, help="marginal-likelihood optimiser restarts")
    p.add_argument("--gp-lags", type=int, default=2, metavar="L",
                   help="NARX lags L: x(t) = [y(t-1)..y(t-L), u(t-1)..u(t-L)] (default 2, the thesis's)")
    p.add_argument("--gp-mean", choices=("auto", *GP_MEANS), default="pm",
                   help="GP-NARX prior mean: pm (the fitted process model, the GP on its residual), "
                        "zero (plain GP-NARX, the thesis's), arx "
                        "(one-step least squares), or auto (zero or pm, whichever free-runs better on held-out data)")
    p.add_argument("--gp-linear-mean", action="store_true", help="same as --gp-mean arx")
    p.add_argument("--gp-odd", default="roll,pitch,yaw_rate", metavar="SUBS",
                   help="subsystems whose GP-NARX is fitted odd about the trim (mirrored command -> mirrored "
                        "response; no free-run offset at rest), comma-separated, or 'none' (default: %(default)s)")
    p.add_argument("--tilt-max-deg", type=float, default=45.0,
                   help="roll/pitch reference clamp of the flown model (the autopilot's, e.g. PX4 MPC_MAN_TILT_MAX)")
    p.add_argument("--yaw-rate-max-deg-s", type=float, default=200.0, help="yaw-rate reference clamp")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--name", default="hybrid", help="model name stored in the file")
    p.add_argument("--notes", default="", help="provenance note stored in the file")
    p.add_argument("--json", action="store_true", help="print the fit summary as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--accept-flagged", action="store_true",
                   help="write the model even when a data-quality verdict is an error (it stays in the summary)")
    add_input_arguments(p)


def _base(value: str):
    """--base: the bundled default, 'none' (pass-through) or a hybrid model file (checked now,
    not after minutes of fitting)."""
    if value == BUNDLED_BASE:
        return value
    if value.lower() == "none":
        return None
    from models.hybrid import HybridVehicle
    from models.loader import load_model

    try:
        m = load_model(value)
    except (OSError, ValueError) as e:
        raise CliError(f"--base {value}: {e}") from None
    if not isinstance(m, HybridVehicle):
        raise CliError(f"--base {value}: needs a kind: hybrid model")
    return value


def run(args: argparse.Namespace) -> int:
    sel = input_options_or_fail(args)
    fly = {s: "auto" for s in SUBSYSTEMS}
    for item in args.fly:
        sub, _, method = item.partition("=")
        sub = sub.replace("-", "_")
        if sub not in SUBSYSTEMS or method not in ("pm", "gp", "auto"):
            raise CliError(f"--fly expects SUB=pm|gp|auto with SUB in {', '.join(SUBSYSTEMS)}, got {item!r}")
        fly[sub] = method
    methods = {sub: getattr(args, f"m_{sub}") for sub in SUBSYSTEMS}
    for sub, m in methods.items():
        if m in ("pm", "gp"):
            fly[sub] = m
    if not (0 < args.tilt_max_deg <= 90 and args.yaw_rate_max_deg_s > 0):
        raise CliError("--tilt-max-deg must be in (0, 90] and --yaw-rate-max-deg-s > 0")
    if args.gp_n_max < 10:
        raise CliError("--gp-n-max must be >= 10")
    if not 1 <= args.gp_lags <= 8:
        raise CliError("--gp-lags must be in 1..8")
    odd = () if args.gp_odd.strip() in ("", "none") else tuple(x.strip().replace("-", "_") for x in args.gp_odd.split(","))
    if any(x not in SUBSYSTEMS for x in odd):
        raise CliError(f"--gp-odd expects 'none' or a comma-separated list of {', '.join(SUBSYSTEMS)}, got {args.gp_odd!r}")
    mean = "arx" if args.gp_linear_mean else args.gp_mean
    progress = no_progress if args.quiet else stderr_progress
    flights = load_or_fail(args.flights, sel)
    progress(f"fit: {len(flights)} segment(s) from {len(args.flights)} file(s)")
    opts = FitOptions(methods=methods, fly=fly, thrust_pm=args.thrust_pm, mass_kg=sel.mass_kg,
                      gp_n_max=args.gp_n_max, gp_sparse_inducing=args.gp_sparse, gp_restarts=args.gp_restarts,
                      lags=args.gp_lags,
                      seed=args.seed, gp_means=("zero", "pm") if mean == "auto" else (mean,),
                      gp_odd=odd, tilt_max_rad=math.radians(args.tilt_max_deg),
                      yaw_rate_max_rad_s=math.radians(args.yaw_rate_max_deg_s), base=_base(args.base))
    notes = args.notes or f"fitted by mavquad fit from {', '.join(args.flights)} ({sel.describe()})"
    used = sorted({n for sub in SUBSYSTEMS for n in (INPUT[sub], OUTPUT[sub])})
    before = quality.input_verdicts(flights, used) + quality.sampling_verdicts(flights, opts.max_delay_s, methods,
                                                                               opts.thrust_pm)
    _refuse_on_errors(before, args.accept_flagged, progress)
    try:
        vehicle, summary = fit_hybrid(flights, opts, progress, name=args.name, notes=notes)
    except (ValueError, MissingSignals) as e:
        raise CliError(str(e)) from None
    vehicle = HybridVehicle(replace(vehicle.config, training_range=quality.command_ranges(flights)))
    masses = {f.meta.get("mass_kg") for f in flights}
    mass_source = ("--mass-kg" if sel.mass_kg is not None else "the log" if masses - {None} else "default")
    fz_thrust = any(not f.has("thrust_n") for f in flights)
    fitted = {sub: r["pm"]["params"] for sub, r in summary.rows.items() if r.get("pm", {}).get("params", {}).get("tp_s")}
    summary.verdicts[:0] = before + [quality.mass_verdict(vehicle.config.mass_kg, mass_source, fz_thrust)] \
        + quality.bandwidth_verdicts(flights, fitted)
    if not args.json:  # with --json they are in the JSON
        print(quality.text(summary.verdicts))
    _refuse_on_errors(summary.verdicts, args.accept_flagged, progress)
    try:
        dump_document(vehicle.to_dict(), args.out)
    except OSError as e:
        raise CliError(f"{args.out}: cannot write ({e.strerror or e})") from None
    flies = {s: ("base" if s in summary.kept else vehicle.config.subsystem(s).use) for s in SUBSYSTEMS}
    progress(f"wrote {args.out} (flies: " + ", ".join(f"{s}={m}" for s, m in flies.items())
             + f"; hover thrust {vehicle.hover_thrust_norm:.3f})")
    for s, k in summary.kept.items():
        progress(f"kept {s}: {k['reason']}; from {k['source']}")
    if args.json:  # the text summary above already shows them
        for v in summary.verdicts:
            if v.level != "info":
                progress(f"FLAGGED {v.code}: {v.message}")
    else:
        print(summary.text())
    if args.json:
        print(json.dumps(json_safe({"out": args.out, "hover_thrust_norm": vehicle.hover_thrust_norm,
                                    "mass_kg": vehicle.config.mass_kg, "subsystems": summary.to_json(),
                                    "kept_from_base": summary.kept,
                                    "verdicts": quality.to_json(summary.verdicts)}),
                         allow_nan=False))
    return 0


def _refuse_on_errors(verdicts, accept: bool, progress) -> None:
    bad = quality.errors(verdicts)
    if not bad:
        return
    if not accept:
        raise CliError("refused, the data cannot support this fit: " + "; ".join(v.message for v in bad)
                       + " (--accept-flagged writes it anyway)")
    progress("writing although flagged: " + "; ".join(v.message for v in bad))
