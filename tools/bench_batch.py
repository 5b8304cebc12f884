"""Batch scaling: the same N fits serially (one process, the tasks' own code path, no Dask)
and on a LocalCluster of W worker processes; and the scheduler's overhead per task.

    python tools/bench_batch.py [--fits 16] [--workers 2] [--gp-n-max 150] [--duration-s 30]

Speedup = serial wall time / cluster wall time for the same tasks; both sides have imported
the fit code first, and the cluster's start-up (processes + imports) is counted apart: it is
paid once per run, not per task. Overhead per task = wall time of --noop
empty tasks on the cluster / their number. On a machine shared with other work the speedup
is what the free cores allow: the load average is printed next to it.
Each task's CPU seconds are reported on both sides (the worker's include its event loop); the
two agree within a few per cent since the embedded cluster runs its workers with
ground.batch.cluster.WORKER_CONFIG (with Dask's defaults a worker's fit took 15-25 % more CPU).
The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_warmup import DEFAULT_S as DEFAULT_WARMUP_S, warm_up  # noqa: E402


def noop(i: int) -> int:
    return i


def warm() -> None:
    """Import what a fit task imports (paid once per worker process, not per task)."""
    import ground.batch.worker  # noqa: F401
    import ground.fit_cli  # noqa: F401
    import ground.validate  # noqa: F401


def make_logs(d: Path, n: int, duration_s: float) -> list[str]:
    from ground.flightlog import FlightLog
    from models.experiment import standard_flights

    paths: list[str] = []
    seed = 0
    while len(paths) < n:
        for name, rec in standard_flights(duration_s, 50.0, None, seed).items():
            if name.startswith("ident_") and len(paths) < n:
                p = d / f"{name}_s{seed}.npz"
                FlightLog.from_columns(*rec).save_npz(p)
                paths.append(str(p))
        seed += 1
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fits", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--gp-n-max", type=int, default=150, help="GP training rows per subsystem (fit cost)")
    ap.add_argument("--duration-s", type=float, default=30.0, help="each synthetic flight's length")
    ap.add_argument("--noop", type=int, default=200, help="empty tasks for the per-task overhead")
    ap.add_argument("--warmup-s", type=float, default=DEFAULT_WARMUP_S,
                    help="spin the CPU this long first [s]: an idle core runs 30-50 %% slower "
                    "for its first 5-10 s of load (tools/bench_warmup.py)")
    args = ap.parse_args(argv)
    warm_up(args.warmup_s, cores=args.workers)  # both cores at their clock before the serial run

    import distributed

    from ground.batch.cluster import local_cluster
    from ground.batch.runner import ClusterOptions, run_tasks
    from ground.batch_cli import add_arguments, build_tasks

    tmp = Path(tempfile.mkdtemp(prefix="bench-batch-"))
    logs = make_logs(tmp, args.fits, args.duration_s)
    p = argparse.ArgumentParser()
    add_arguments(p)
    fit_opts = ["--gp-n-max", str(args.gp_n_max), "--gp-restarts", "0"]

    def tasks(out: str):
        return build_tasks(p.parse_args(["fit", *logs, "--out", out, "--quiet", *fit_opts]))

    print(f"{args.fits} fits (fit {' '.join(fit_opts)}, {args.duration_s:g} s flights at 50 Hz), "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", file=sys.stderr)
    warm()
    t0, c0 = time.perf_counter(), time.process_time()
    serial = [t.fn(*t.args) for t in tasks(str(tmp / "serial"))]
    serial_s, serial_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    assert all(r["status"] == "ok" for r in serial), [r["error"] for r in serial]

    t0 = time.perf_counter()
    with local_cluster(args.workers) as cluster, distributed.Client(cluster) as client:
        client.wait_for_workers(args.workers)
        client.run(warm)
        start_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        rows = run_tasks(tasks(str(tmp / "cluster")), tmp / "cluster", ClusterOptions(), "bench", quiet=True,
                         client=client)
        cluster_s = time.perf_counter() - t1
        assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
        client.gather(client.map(noop, range(10), pure=False))  # warm
        t2 = time.perf_counter()
        client.gather(client.map(noop, range(args.noop), pure=False))
        overhead_ms = 1e3 * (time.perf_counter() - t2) / args.noop
    task_s = sum(r["elapsed_s"] for r in serial) / len(serial)
    task_cpu_serial = sum(r["cpu_s"] for r in serial) / len(serial)
    task_cpu_cluster = sum(r["cpu_s"] for r in rows) / len(rows)
    load = os.getloadavg()[0]
    result = {"fits": args.fits, "workers": args.workers, "serial_s": serial_s, "cluster_s": cluster_s,
              "cluster_start_s": start_s, "speedup": serial_s / cluster_s,
              "speedup_with_start": serial_s / (cluster_s + start_s), "task_mean_s": task_s,
              "serial_cpu_s": serial_cpu_s, "task_cpu_s_serial": task_cpu_serial,
              "task_cpu_s_cluster": task_cpu_cluster,
              "overhead_ms_per_task": overhead_ms, "load_average_1min": load, "cores": os.cpu_count()}
    print(f"{'':28s}{'wall s':>10s}")
    print(f"{'serial (one process)':28s}{serial_s:10.2f}")
    print(f"{f'{args.workers} workers':28s}{cluster_s:10.2f}   speedup {result['speedup']:.2f}x")
    print(f"{'  + start-up and imports':28s}{start_s:10.2f}   speedup {result['speedup_with_start']:.2f}x")
    print(f"{'mean task':28s}{task_s:10.2f}   CPU {task_cpu_serial:.2f} s serial, {task_cpu_cluster:.2f} s on a "
          "worker process")
    print(f"scheduler overhead per task: {overhead_ms:.2f} ms ({args.noop} empty tasks); load average {load:.1f}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
