"""Recorder durability under repeated SIGKILL at random (seeded) moments (issue 7).

A live loopback stream (ATTITUDE at 200 Hz plus a LOCAL_POSITION_NED and a HEARTBEAT mix,
MAVLink 1 and 2) goes to `mavquad record`; the recorder is SIGKILLed at a random moment;
the log must still read with ground.readers and pymavlink, and must hold every packet sent
more than 0.2 s before the kill. Repeated with fresh recorders; SIGINT is checked too
(SIGTERM is in tests/test_ground_recorder.py).
"""

from __future__ import annotations

import json
import os
import random
import signal
import threading
import time

from pymavlink import mavutil

from ground.readers import read_log
from test_ground_recorder import _mav, _start_cli_recorder, _udp

KILLS = 7
LOSS_LIMIT_S = 0.2


class Stream:
    """Sends ATTITUDE (time_boot_ms = 5 ms steps) at ~200 Hz from a thread; remembers
    (monotonic send time, time_boot_ms) of each ATTITUDE."""

    def __init__(self, dest):
        self.dest = dest
        self.sock = _udp()
        self.sent: list[tuple[float, int]] = []
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        mav, mav1 = _mav(1), _mav(1, v1=True)
        mav1.WIRE_PROTOCOL_VERSION = "1.0"
        k = 0
        while not self._stop.is_set():
            m = mav1 if k % 7 == 0 else mav
            ms = 5 * k
            try:
                self.sock.sendto(m.attitude_encode(ms, 0.001 * k, 0.0, 0.0, 0, 0, 0).pack(m), self.dest)
                self.sent.append((time.monotonic(), ms))
                if k % 2 == 0:
                    self.sock.sendto(mav.local_position_ned_encode(ms, 0.0, 0.0, -1.0, 0, 0, 0).pack(mav), self.dest)
                if k % 200 == 0:
                    self.sock.sendto(mav.heartbeat_encode(2, 3, 0, 0, 0).pack(mav), self.dest)
            except OSError:  # the recorder is gone (ICMP port unreachable): keep going
                pass
            k += 1
            time.sleep(0.005)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self.thread.join(5)
        self.sock.close()


def _pymavlink_count(path) -> int:
    m = mavutil.mavlink_connection(str(path))
    n = 0
    while m.recv_match() is not None:
        n += 1
    m.close()
    return n


def test_repeated_sigkill_loses_at_most_0p2_s(tmp_path):
    rng = random.Random(20261215)
    losses = []
    for i in range(KILLS):
        out = tmp_path / f"kill{i}.tlog"
        proc, dest = _start_cli_recorder(out, "--quiet")
        try:
            with Stream(dest) as stream:
                # kill somewhere between 0.3 and 1.5 s into the stream
                time.sleep(rng.uniform(0.3, 1.5))
                t_kill = time.monotonic()
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait(10)
                sent = list(stream.sent)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
            proc.stderr.close()
            proc.stdout.close()
        assert proc.returncode == -signal.SIGKILL
        log = read_log(out)  # ground.readers reads it ...
        roll = log.series["roll_rad"]
        last_ms = round(roll.t_s[-1] * 1000)
        must_have = max((ms for t, ms in sent if t <= t_kill - LOSS_LIMIT_S), default=0)
        assert last_ms >= must_have, f"kill {i}: lost {(sent[-1][1] - last_ms) / 1000:.3f} s"
        # ... no sample is made up or out of order ...
        assert all(b > a for a, b in zip(roll.t_s, roll.t_s[1:]))
        # ... and so does pymavlink (a torn last record at most, never a broken file)
        n = _pymavlink_count(out)
        assert n >= len([1 for t, _ in sent if t <= t_kill - LOSS_LIMIT_S])
        losses.append((sent[-1][1] - last_ms) / 1000)
    assert len(losses) == KILLS


def test_sigint_flushes_and_closes(tmp_path):
    out = tmp_path / "int.tlog"
    proc, dest = _start_cli_recorder(out, "--json", "--quiet")
    try:
        with Stream(dest) as stream:
            time.sleep(0.5)
            sent_before = len(stream.sent)  # every one of these is in the recorder's socket by now
            proc.send_signal(signal.SIGINT)
            stdout, _ = proc.communicate(timeout=10)
            sent_by_exit = len(stream.sent)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == 0
    summary = json.loads(stdout.strip().splitlines()[-1])
    got = summary["messages"]["ATTITUDE"]
    # the stop records what had arrived, however far behind a loaded machine left the recorder
    assert sent_before <= got <= sent_by_exit
    assert len(read_log(out).series["roll_rad"].t_s) == got  # everything counted is on disk
