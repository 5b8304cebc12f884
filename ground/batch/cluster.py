"""Where tasks run: an embedded LocalCluster (default) or a running scheduler (--scheduler).

Nothing else differs between the two: the same tasks, the same result handling.
Dask is imported here only, lazily, so every other command works without the extra.
"""

from __future__ import annotations

import contextlib
import logging
import os
from typing import Iterator

# Each worker process runs one task at a time; BLAS threads on top only add contention
# (the GP fits are small dense linear algebra). Set in the worker's environment before
# numpy loads there.
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

# Dask settings for the embedded cluster's workers, measured with tools/bench_batch.py: with
# Dask's defaults a fit took 15-25 % more CPU on a worker than the same fit alone, so 2 workers
# gave 1.35x instead of 2x. Two causes, both in the worker process:
# - MALLOC_TRIM_THRESHOLD_=65536 (Dask's pre-spawn default) disables glibc's dynamic mmap
#   threshold: every numpy temporary over 128 KiB is a fresh mmap, ~57 000 page faults per fit
#   against ~500. None leaves glibc's own adaptive default.
# - the event loop wakes ~120 times a second (tick every 20 ms, the profiler every 10 ms, the
#   memory and system monitors), and each wake-up takes the GIL from the running task; these
#   only feed the dashboard's diagnostics, so once a second is plenty.
# They are Dask config (not environment): Nanny snapshots dask.config when it spawns a worker.
WORKER_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                 "distributed.admin.tick.interval": "1s",
                 "distributed.worker.profile.enabled": False,
                 "distributed.worker.memory.monitor-interval": "1s",
                 "distributed.admin.system-monitor.interval": "1s"}


class BatchUnavailable(RuntimeError):
    """The `batch` extra (dask[distributed]) is not installed."""


def import_distributed():
    try:
        import distributed
    except ImportError:
        raise BatchUnavailable("needs Dask: pip install 'mavquad[batch]' (dask[distributed])") from None
    return distributed


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


@contextlib.contextmanager
def client(scheduler: str | None = None, workers: int | None = None,
           dashboard: str | None = "127.0.0.1:8787", processes: bool = True) -> Iterator[object]:
    """A `distributed.Client`: connected to `scheduler` (tcp://HOST:PORT) when given, else to
    a LocalCluster of `workers` single-threaded worker processes bound to 127.0.0.1.
    `dashboard` None: no dashboard (tests)."""
    distributed = import_distributed()
    if scheduler:
        with distributed.Client(scheduler, timeout="30s") as c:
            yield c
        return
    with local_cluster(workers or default_workers(), dashboard, processes) as cluster, \
            distributed.Client(cluster) as c:
        yield c


def local_cluster(n_workers: int, dashboard: str | None = None, processes: bool = True):
    """`n_workers` single-threaded workers on 127.0.0.1, one BLAS thread each. Without a
    dashboard the scheduler's small HTTP server (health routes) still runs: on a free port,
    not on 8787, which another user of the machine may hold."""
    distributed = import_distributed()
    import dask

    extra = {} if dashboard else {"scheduler_kwargs": {"dashboard_address": "127.0.0.1:0"}}
    with dask.config.set(WORKER_CONFIG):
        return distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=processes,
                                        host="127.0.0.1", dashboard_address=dashboard,
                                        silence_logs=logging.ERROR, env=dict(WORKER_ENV), **extra)


def dashboard_link(c) -> str | None:
    """The dashboard URL when the scheduler serves one (it needs bokeh), else None."""
    import importlib.util

    if importlib.util.find_spec("bokeh") is None:
        return None
    try:
        services = c.scheduler_info().get("services", {})
    except Exception:  # an old or odd scheduler: no dashboard to announce
        return None
    if "dashboard" not in services:
        return None
    return c.dashboard_link
