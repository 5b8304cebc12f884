"""Flight recorder: a MAVLink link -> a standard .tlog, optionally forwarding to a GCS.

Every valid packet from the vehicle link (and, when forwarding, from the GCS links) is
written behind its receive time in Unix µs, as MAVProxy and QGroundControl do. Forwarding
makes the recorder a pass-through: vehicle packets go to every GCS link, GCS packets go to
the vehicle, so a pilot can fly while it records.

Crash safety: the writer flushes at least every `flush_interval_s` (50 ms) of wall time,
also while the link is quiet (the loop wakes at least every 50 ms), so a SIGKILL loses at
most about 0.1 s. SIGINT/SIGTERM stop the loop; the log is then flushed, fsynced and closed.
"""

from __future__ import annotations

import select
import signal
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from pymavlink import mavutil

from sitl.tlog import TlogWriter

POLL_S = 0.05  # longest the loop sleeps: bounds flush latency and stop latency
DRAIN_MAX_S = 1.0  # on a stop, how long to keep recording what has already arrived [s]


@dataclass
class RecorderStats:
    packets: int = 0
    bytes: int = 0
    forwarded: int = 0
    started_s: float = 0.0
    elapsed_s: float = 0.0
    by_message: Counter = field(default_factory=Counter)
    by_system: Counter = field(default_factory=Counter)

    def summary(self, path: Path) -> dict:
        return {"out": str(path), "packets": self.packets, "bytes": self.bytes, "forwarded": self.forwarded,
                "duration_s": round(self.elapsed_s, 3),
                "packets_per_s": round(self.packets / self.elapsed_s, 1) if self.elapsed_s > 0 else 0.0,
                "messages": dict(self.by_message.most_common()),
                "systems": {str(k): v for k, v in sorted(self.by_system.items())}}


def _open(url: str, source_system: int, baud: int):
    return mavutil.mavlink_connection(url, source_system=source_system, baud=baud, autoreconnect=True)


def bound_address(conn) -> str | None:
    """'host:port' a UDP-in/TCP-in connection actually listens on (port 0 -> OS-assigned)."""
    sock = getattr(conn, "port", None)
    if hasattr(sock, "getsockname"):
        host, port = sock.getsockname()[:2]
        return f"{host}:{port}"
    return None


class Recorder:
    """Owns the vehicle link, the GCS links and the writer; `run` loops until stopped."""

    def __init__(self, connect: str, out: str | Path, force: bool = False, forward: list[str] | None = None,
                 heartbeat: bool | None = None, source_system: int = 254, baud: int = 115200,
                 flush_interval_s: float = 0.05, clock: Callable[[], float] = time.time):
        self.out = Path(out)
        # open the log first: refusing to overwrite must happen before any link is opened
        self.writer = TlogWriter(self.out, overwrite=force, flush_interval_s=flush_interval_s)
        try:
            self.vehicle = _open(connect, source_system, baud)
            self.gcs = [_open(u, source_system, baud) for u in (forward or [])]
        except Exception:
            self.writer.close()
            raise
        # Without a GCS to wake it up, a vehicle on udpout/tcp sends nothing until it hears
        # a heartbeat; with forwarding the GCS's own heartbeats pass through.
        self.heartbeat = (not self.gcs) if heartbeat is None else heartbeat
        self.clock = clock
        self.stats = RecorderStats()
        self._stop = threading.Event()
        self._last_hb = 0.0

    @property
    def address(self) -> str | None:
        return bound_address(self.vehicle)

    def stop(self) -> None:
        self._stop.set()

    def install_signal_handlers(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: self.stop())

    def _pump(self, src, dsts: list, budget: int = 2000) -> int:
        """Record (and forward) what `src` has ready, at most `budget` packets per call, so a
        flooding link still lets the loop flush, report status and serve the other links."""
        n = 0
        while n < budget:
            try:
                msg = src.recv_msg()
            except (OSError, ConnectionError):
                return n
            if msg is None:
                return n
            if msg.get_type() == "BAD_DATA":
                continue
            buf = msg.get_msgbuf()
            now = self.clock()
            self.writer.write(int(now * 1e6), bytes(buf))
            self.stats.packets += 1
            self.stats.bytes = self.writer.bytes
            self.stats.by_message[msg.get_type()] += 1
            self.stats.by_system[msg.get_srcSystem()] += 1
            for d in dsts:
                try:
                    d.write(buf)
                    self.stats.forwarded += 1
                except OSError:
                    pass  # a GCS that went away must not stop the recording
            n += 1
        return n

    def run(self, duration_s: float | None = None, status: Callable[[RecorderStats], None] | None = None,
            status_interval_s: float = 1.0) -> RecorderStats:
        self.stats.started_s = t0 = self.clock()
        next_status = t0 + status_interval_s
        links = [self.vehicle] + self.gcs
        try:
            while not self._stop.is_set():
                now = self.clock()
                if duration_s is not None and now - t0 >= duration_s:
                    break
                if self.heartbeat and now - self._last_hb >= 1.0:
                    self._send_heartbeat()
                    self._last_hb = now
                fds = [c.fd for c in links if getattr(c, "fd", None) is not None]
                if len(fds) == len(links):
                    try:
                        select.select(fds, [], [], POLL_S)
                    except (OSError, ValueError):
                        time.sleep(POLL_S)
                else:
                    time.sleep(0.005)  # a link without a selectable fd: poll
                self._pump_all()
                now = self.clock()
                self.writer.tick(int(now * 1e6))
                self.stats.elapsed_s = now - t0
                if status is not None and now >= next_status:
                    status(self.stats)
                    next_status = now + status_interval_s
            if self._stop.is_set():  # asked to stop (SIGINT / SIGTERM): keep what has already arrived
                self._drain()
        finally:
            self.stats.elapsed_s = self.clock() - t0
            self.close()
        return self.stats

    def _drain(self) -> None:
        """Record what the links already hold (a loaded machine may be behind by a few hundred
        packets), for at most DRAIN_MAX_S: a link that keeps flooding must not block the exit."""
        end = time.monotonic() + DRAIN_MAX_S
        while time.monotonic() < end and self._pump_all():
            pass

    def _pump_all(self) -> int:
        """One pass over every link: the vehicle to the GCSs, each GCS to the vehicle."""
        n = self._pump(self.vehicle, self.gcs)
        for g in self.gcs:
            n += self._pump(g, [self.vehicle])
        return n

    def _send_heartbeat(self) -> None:
        try:
            self.vehicle.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID,
                                            0, 0, 0)
        except (OSError, ConnectionError):
            pass  # udpin before the vehicle spoke has nowhere to send yet

    def close(self) -> None:
        self.writer.close()
        for c in [self.vehicle] + self.gcs:
            try:
                c.close()
            except Exception:  # closing a dead link: nothing left to do
                pass
