"""Reader throughput on a synthetic 50 MB tlog, against pymavlink's own mavlogdump.py.

Writes the log in a temporary directory (never kept unless --keep), then times, on the same
file in the same run:
- ours, framing only: ground.readers.tlog_scan.scan (every record indexed);
- ours, decode all: scan + CRC check + field decode of every message type in the file
  (the like-for-like comparison with mavlogdump, which decodes everything);
- ours, full: ground.readers.read_log -> FlightLog (CRC-checked decode of the messages used);
- anchor: `mavlogdump.py FILE` (pymavlink's tool, output to /dev/null), as a subprocess;
- anchor 2: a mavutil.mavlink_connection(FILE).recv_msg() loop in-process (parsing only).
Prints a table; the last line is one JSON object with every figure and the ratios.

    python tools/bench_readers.py [--size-mb 50] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _mavlogdump() -> list[str]:
    exe = shutil.which("mavlogdump.py") or str(Path(sys.executable).parent / "mavlogdump.py")
    if Path(exe).exists():
        return [sys.executable, exe]
    return [sys.executable, "-m", "pymavlink.tools.mavlogdump"]


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-mb", type=float, default=50.0)
    ap.add_argument("--keep", help="write the log into this directory and keep it")
    args = ap.parse_args(argv)

    from pymavlink import mavutil

    from ground.readers import read_log
    from ground.readers.tlog_scan import decode, scan
    from ground.tlog_synth import write_synthetic_tlog

    tmp = None if args.keep else tempfile.TemporaryDirectory(prefix="bench_readers_")
    folder = Path(args.keep or tmp.name)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "bench.tlog"
    try:
        print(f"writing {args.size_mb:.0f} MB synthetic tlog to {path} ...", file=sys.stderr)
        t_gen, packets = _timed(lambda: write_synthetic_tlog(path, 1e7, overwrite=True,
                                                             max_bytes=int(args.size_mb * 1e6)))
        mb = path.stat().st_size / 1e6
        t_scan, ix = _timed(lambda: scan(path))
        t_read, log = _timed(lambda: read_log(path))

        def decode_all() -> int:
            index = scan(path)
            return sum(decode(index, name).fields.size for name in index.names().values()
                       if not name.startswith("UNKNOWN_"))

        t_all, n_all = _timed(decode_all)
        print("running mavlogdump.py ...", file=sys.stderr)
        t_dump, rc = _timed(lambda: subprocess.run(_mavlogdump() + [str(path)], stdout=subprocess.DEVNULL,
                                                   stderr=subprocess.DEVNULL).returncode)
        print("running mavutil recv_msg loop ...", file=sys.stderr)

        def pymavlink_loop() -> int:
            m = mavutil.mavlink_connection(str(path))
            n = 0
            while m.recv_msg() is not None:
                n += 1
            return n

        t_loop, n_loop = _timed(pymavlink_loop)
    finally:
        if tmp is not None:
            tmp.cleanup()

    rows = [("ours: scan (framing, all records)", t_scan, len(ix)),
            ("ours: scan + CRC + decode every message", t_all, n_all),
            ("ours: read_log -> FlightLog", t_read, len(ix)),
            ("pymavlink mavlogdump.py (anchor)", t_dump, packets),
            ("pymavlink mavutil recv_msg loop", t_loop, n_loop)]
    print(f"\nfile: {mb:.1f} MB, {packets} packets (generated in {t_gen:.1f} s); mavlogdump exit {rc}")
    print(f"{'reader':38s} {'time s':>8s} {'MB/s':>8s} {'msgs/s':>11s} {'vs mavlogdump':>14s}")
    for name, t, n in rows:
        print(f"{name:38s} {t:8.2f} {mb / t:8.2f} {n / t:11.0f} {t_dump / t:13.1f}x")
    result = {
        "file_mb": round(mb, 2), "packets": packets, "signals": len(log.series),
        "scan_s": round(t_scan, 3), "scan_mb_s": round(mb / t_scan, 2), "scan_msgs_s": round(len(ix) / t_scan),
        "decode_all_s": round(t_all, 3), "decode_all_mb_s": round(mb / t_all, 2),
        "decode_all_msgs_s": round(n_all / t_all), "decode_all_msgs": n_all,
        "ratio_decode_all_vs_mavlogdump": round(t_dump / t_all, 1),
        "read_log_s": round(t_read, 3), "read_log_mb_s": round(mb / t_read, 2),
        "read_log_msgs_s": round(len(ix) / t_read),
        "mavlogdump_s": round(t_dump, 3), "mavlogdump_mb_s": round(mb / t_dump, 3),
        "mavlogdump_msgs_s": round(packets / t_dump), "mavlogdump_exit": rc,
        "mavutil_loop_s": round(t_loop, 3), "mavutil_loop_msgs": n_loop,
        "ratio_read_log_vs_mavlogdump": round(t_dump / t_read, 1),
        "ratio_scan_vs_mavlogdump": round(t_dump / t_scan, 1),
        "ratio_read_log_vs_mavutil_loop": round(t_loop / t_read, 1),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
