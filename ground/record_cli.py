"""`mavquad record`: record a MAVLink link to a .tlog, optionally forwarding to a GCS."""

from __future__ import annotations

import json
import sys

from ground.cli import CliError
from ground.recorder import Recorder, RecorderStats


def add_arguments(p) -> None:
    p.add_argument("--connect", required=True,
                   help="vehicle link, any pymavlink connection string (udpin:127.0.0.1:14550, "
                        "udpout:HOST:PORT, tcp:HOST:PORT, /dev/ttyUSB0, ...)")
    p.add_argument("--out", required=True, help="telemetry log to write (.tlog)")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.add_argument("--forward", action="append", default=[], metavar="URL",
                   help="pass-through to a GCS link (repeatable), e.g. udpout:127.0.0.1:14551")
    p.add_argument("--heartbeat", choices=["auto", "on", "off"], default="auto",
                   help="send GCS heartbeats to the vehicle (auto: only when not forwarding)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument("--baud", type=int, default=115200, help="serial baud rate")
    p.add_argument("--source-system", type=int, default=254, help="MAVLink system id of our heartbeats")
    p.add_argument("--quiet", action="store_true", help="no status line while recording")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def _status(stats: RecorderStats, state: dict) -> None:
    dt = max(stats.elapsed_s - state["t"], 1e-9)
    rate = (stats.packets - state["n"]) / dt
    state.update(t=stats.elapsed_s, n=stats.packets)
    print(f"\r{stats.elapsed_s:8.1f} s  {stats.packets:9d} packets  {rate:7.0f} pkt/s  "
          f"{stats.bytes / 1e6:8.2f} MB", end="", file=sys.stderr, flush=True)


def run(args) -> int:
    hb = {"auto": None, "on": True, "off": False}[args.heartbeat]
    try:
        rec = Recorder(args.connect, args.out, force=args.force, forward=args.forward, heartbeat=hb,
                       source_system=args.source_system, baud=args.baud)
    except FileExistsError as e:
        raise CliError(f"{e} (use --force)") from None
    except Exception as e:  # a bad connection string or a port in use: one line for the user
        raise CliError(f"cannot open {args.connect}: {e}") from None
    rec.install_signal_handlers()
    where = rec.address or args.connect
    print(f"recording {where} -> {args.out}" + (f", forwarding to {', '.join(args.forward)}" if args.forward else ""),
          file=sys.stderr, flush=True)
    state = {"t": 0.0, "n": 0}
    stats = rec.run(args.duration, None if args.quiet else (lambda s: _status(s, state)))
    summary = stats.summary(rec.out)
    if not args.quiet:
        print(file=sys.stderr)
    if args.json:
        print(json.dumps(summary))
    else:
        top = ", ".join(f"{k} {v}" for k, v in list(summary["messages"].items())[:8])
        print(f"{summary['out']}: {summary['packets']} packets, {summary['bytes'] / 1e6:.2f} MB in "
              f"{summary['duration_s']:.1f} s ({summary['packets_per_s']:.0f} pkt/s); "
              f"forwarded {summary['forwarded']}; {top or 'no messages'}")
    return 0
