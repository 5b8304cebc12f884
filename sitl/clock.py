"""The one fixed-rate clock: simulated time is tick / rate, never a wall-clock reading.

Real-time pacing uses *sleep debt*: tick k is due at start + k / (rate * speedup) on the
monotonic clock, and the loop sleeps only the time it is ahead of that schedule. Being
late shortens the next sleeps instead of accumulating, so there is no drift over hours;
after a long stall (more than `max_lag_s` behind, e.g. a debugger pause) the schedule is
re-anchored rather than sprinting to catch up. Lockstep never sleeps.

The wall clock and the sleep are injected, so pacing is testable without waiting.
"""

from __future__ import annotations

import time
from typing import Callable


class Clock:
    def __init__(self, rate_hz: float, speedup: float = 1.0, lockstep: bool = False,
                 now_fn: Callable[[], float] = time.monotonic, sleep_fn: Callable[[float], None] = time.sleep,
                 max_lag_s: float = 0.5):
        if rate_hz <= 0.0 or speedup <= 0.0:
            raise ValueError("Clock: rate_hz and speedup must be > 0")
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self._int_rate = int(self.rate_hz) if self.rate_hz.is_integer() else 0
        self.speedup = float(speedup)
        self.lockstep = bool(lockstep)
        self._now = now_fn
        self._sleep = sleep_fn
        self.max_lag_s = max_lag_s
        self.tick = 0
        self._anchor_tick = 0
        self._anchor_wall: float | None = None
        self.overruns = 0  # ticks that started later than one period behind schedule
        self.resyncs = 0
        self.last_jitter_s = 0.0  # how late the last tick started vs its due time (real time)

    @property
    def t_s(self) -> float:
        return self.tick / self.rate_hz

    @property
    def time_us(self) -> int:
        # integer arithmetic when the rate is a whole number of Hz: exact for any run length
        if self._int_rate:
            return (self.tick * 1_000_000) // self._int_rate
        return int(round(self.t_s * 1e6))

    @property
    def time_ms(self) -> int:
        return self.time_us // 1000

    def start(self) -> None:
        """Anchor the real-time schedule: the current tick is due now."""
        self._anchor_wall = self._now()
        self._anchor_tick = self.tick

    def due_wall_s(self, tick: int) -> float:
        """Monotonic time at which `tick` is scheduled (real-time modes)."""
        if self._anchor_wall is None:
            self._anchor_wall = self._now()
            self._anchor_tick = self.tick
        return self._anchor_wall + (tick - self._anchor_tick) / (self.rate_hz * self.speedup)

    def wait_for_next(self) -> float:
        """Pace to the next tick's due time (no-op in lockstep); returns the lateness [s]."""
        if self.lockstep:
            return 0.0
        due = self.due_wall_s(self.tick + 1)
        debt = due - self._now()
        if debt > 0.0:
            self._sleep(debt)
            self.last_jitter_s = max(0.0, self._now() - due)
            return 0.0
        late = -debt
        self.last_jitter_s = late
        if late > self.dt / self.speedup:
            self.overruns += 1
        if late > self.max_lag_s:
            self._anchor_wall = self._now()
            self._anchor_tick = self.tick + 1
            self.resyncs += 1
        return late

    def advance(self) -> int:
        self.tick += 1
        return self.tick
