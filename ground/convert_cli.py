"""`mavquad convert LOG --to csv`: any supported log -> CSV (or NPZ), SI and NED/FRD."""

from __future__ import annotations

import sys
from pathlib import Path

from ground.cli import CliError
from ground.export import write_csv
from ground.readers import UnknownFormat, read_log
from ground.readers.sticks import load_stick_map


def add_arguments(p) -> None:
    p.add_argument("log", help="tlog, ULog, DataFlash .bin, CSV (+ column map) or NPZ")
    p.add_argument("--to", choices=["csv", "npz"], default="csv", help="output format")
    p.add_argument("--out", help="output file (default: LOG with the new extension)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="resample to a uniform grid (commands held, responses interpolated); "
                        "default: every sample time, empty cells where a signal has none")
    p.add_argument("--max-gap", type=float, default=0.1, metavar="S", help="with --rate: leave cells empty "
                   "across gaps longer than this")
    p.add_argument("--column-map", help="YAML column map when LOG is a CSV")
    p.add_argument("--stick-map", help="YAML stick map for RC / MANUAL_CONTROL commands")
    p.add_argument("--force", action="store_true", help="overwrite --out")


def run(args) -> int:
    src = Path(args.log)
    out = Path(args.out) if args.out else src.with_name(src.name.split(".")[0] + f".{args.to}")
    if out.resolve() == src.resolve():
        raise CliError(f"{out} is the input; pass --out")
    if out.exists() and not args.force:
        raise CliError(f"{out} exists; refusing to overwrite it (use --force)")
    opts = {"stick_map": load_stick_map(args.stick_map)} if args.stick_map else {}
    try:
        log = read_log(src, args.column_map, **opts)
    except (FileNotFoundError, UnknownFormat, TypeError) as e:
        raise CliError(str(e)) from None
    if args.to == "npz":
        log.save_npz(out)
        print(f"{out}: {len(log.series)} signals", file=sys.stderr)
        return 0
    n = write_csv(log, out, args.rate, args.max_gap, overwrite=True)
    print(f"{out}: {n} rows, {len(log.series)} signals ({', '.join(log.series)}); "
          f"missing: {', '.join(log.meta.get('missing', [])) or 'none'}", file=sys.stderr)
    return 0
