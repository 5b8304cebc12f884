"""Bring the CPU to its working clock before a benchmark measures anything.

On the 2-vCPU VMs this project is measured on, a core that has been idle runs the same
Python loop 30-50 % slower for the first 5-10 s of load (host power management): three
back-to-back runs of the bare physics loop gave 80x, 101x, 120x real time. A benchmark
that measures A then B on a cold machine would credit B with the warm-up. Every bench
calls `warm_up()` first, on each core it will use.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import time

DEFAULT_S = 10.0  # long enough for the clock to settle (measured: 5-10 s)


def _spin(seconds: float) -> int:
    end, n = time.perf_counter() + seconds, 0
    while time.perf_counter() < end:
        n += 1
    return n


def warm_up(seconds: float = DEFAULT_S, cores: int = 1) -> None:
    """Spin `cores` processes (this one included) for `seconds` of wall time."""
    if seconds <= 0:
        return
    print(f"warming up the CPU for {seconds:g} s on {cores} core(s) ...", file=sys.stderr, flush=True)
    others = [mp.get_context("spawn").Process(target=_spin, args=(seconds,)) for _ in range(cores - 1)]
    for p in others:
        p.start()
    _spin(seconds)
    for p in others:
        p.join()
