"""Swarm benchmark: N vehicles in one lockstep emulator process (sitl/swarm.py).

For N = 1, 5, 10, 20 (or --counts) vehicles hovering in GUIDED at 5 m, each with its full
default telemetry pushed to one UDP peer (a ground station's port, as `mavquad sitl
--count N` does): simulated seconds per wall second and vehicle-ticks per wall second, on
the physics model and (when present) the hybrid model. Goal: 10 vehicles >= 10x real time
on 2 cores. `sim s / CPU s` divides by this process's CPU time instead of the wall clock:
on a machine shared with other work it shows what the loop itself costs. Table on stdout,
the last line one JSON object with every figure.

    python tools/bench_swarm.py                    # 10 simulated s per case
    python tools/bench_swarm.py --seconds 3 --counts 1 5
    python tools/bench_swarm.py --rate 200         # a coarser physics rate
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_warmup import DEFAULT_S as DEFAULT_WARMUP_S, warm_up  # noqa: E402
sys.path.insert(0, str(ROOT / "tools"))

from bench_sitl import hover, models  # noqa: E402
from sitl.config import Endpoint, SitlConfig  # noqa: E402
from sitl.swarm import Swarm, line_configs  # noqa: E402


def swarm_speed(model_path: Path, count: int, sim_s: float, rate_hz: float) -> dict:
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the GCS port everyone pushes to
    peer.bind(("127.0.0.1", 0))
    base = SitlConfig(model=str(model_path), rate_hz=rate_hz, bind=Endpoint("127.0.0.1", 0), lockstep=True,
                      targets=(Endpoint("127.0.0.1", peer.getsockname()[1]),))
    swarm = Swarm([replace(c, bind=Endpoint("127.0.0.1", 0)) for c in line_configs(base, count, 3.0)])
    try:
        for e in swarm.emulators:
            hover(e)
        swarm.step_for(2.0)  # take off first
        tx0 = sum(e.link.stats.tx_packets for e in swarm.emulators)
        t0, c0 = time.perf_counter(), time.process_time()
        swarm.step_for(sim_s)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        tx = sum(e.link.stats.tx_packets for e in swarm.emulators) - tx0
        alt = min(-e.vehicle.state.pos_ned_m[2] for e in swarm.emulators)
    finally:
        swarm.close()
        peer.close()
    ticks = count * int(round(sim_s * rate_hz))
    return {"vehicles": count, "speedup": sim_s / wall, "vehicle_ticks_per_s": ticks / wall,
            "speedup_per_cpu_s": sim_s / cpu,
            "telemetry_msgs_per_sim_s": tx / sim_s, "min_alt_m": alt, "wall_s": wall}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per case")
    ap.add_argument("--counts", type=int, nargs="+", default=[1, 5, 10, 20], help="swarm sizes")
    ap.add_argument("--rate", type=float, default=400.0, help="physics rate [Hz]")
    ap.add_argument("--model", action="append", default=[], metavar="PATH", help="model(s) (default: bundled)")
    ap.add_argument("--warmup-s", type=float, default=DEFAULT_WARMUP_S,
                    help="spin the CPU this long first [s]: an idle core runs 30-50 %% slower "
                    "for its first 5-10 s of load (tools/bench_warmup.py)")
    a = ap.parse_args(argv)
    warm_up(a.warmup_s)
    ms = {Path(p).stem: Path(p) for p in a.model} or models()
    rows = []
    print(f"{'model':<18}{'N':>4}{'sim s / wall s':>16}{'vehicle-ticks/s':>17}{'sim s / CPU s':>15}"
          f"{'telemetry msg/sim s':>21}{'min alt m':>11}", flush=True)
    for name, path in ms.items():
        for n in a.counts:
            r = {"model": name, "rate_hz": a.rate, **swarm_speed(path, n, a.seconds, a.rate)}
            rows.append(r)
            print(f"{name:<18}{n:>4}{r['speedup']:>16.2f}{r['vehicle_ticks_per_s']:>17.0f}{r['speedup_per_cpu_s']:>15.2f}"
                  f"{r['telemetry_msgs_per_sim_s']:>21.0f}{r['min_alt_m']:>11.2f}", flush=True)
    goal = [r for r in rows if r["vehicles"] == 10]
    summary = {"cases": rows, "cpu_count": os.cpu_count(), "load_average": list(os.getloadavg()),
               "goal_10_vehicles_10x": {r["model"]: r["speedup"] >= 10.0 for r in goal}}
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
