"""Recorder: live loopback round trip, forwarding, crash safety (SIGKILL), no overwrite."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground.readers import read_log
from ground.recorder import Recorder

REPO = Path(__file__).resolve().parents[1]


def _mav(sysid: int, v1: bool = False) -> mavlink.MAVLink:
    m = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1 if sysid != 255 else 190)
    if v1:
        m.WIRE_PROTOCOL_VERSION = "1.0"
    return m


def _udp() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(5.0)
    return s


def _addr(text: str) -> tuple[str, int]:
    host, port = text.rsplit(":", 1)
    return host, int(port)


def _wait(pred, timeout_s: float = 10.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_live_round_trip_with_forwarding(tmp_path):
    gcs = _udp()
    out = tmp_path / "flight.tlog"
    rec = Recorder("udpin:127.0.0.1:0", out, forward=[f"udpout:127.0.0.1:{gcs.getsockname()[1]}"])
    thread = threading.Thread(target=rec.run, daemon=True)
    thread.start()
    veh = _udp()
    dest = _addr(rec.address)
    mav, mav1, gmav = _mav(1), _mav(1, v1=True), _mav(255)
    sent_roll = []
    n = 150
    for k in range(n):
        roll = 0.3 * np.sin(0.1 * k)
        sent_roll.append(np.float32(roll))
        m = mav1 if k % 5 == 0 else mav  # mixed MAVLink 1 and 2, as real links are
        veh.sendto(m.attitude_encode(10 * k, roll, -0.1, 1.5, 0.01, 0.02, 0.03).pack(m), dest)
        veh.sendto(mav.local_position_ned_encode(10 * k, 0.01 * k, 0.0, -2.0, 1.0, 0.0, 0.0).pack(mav), dest)
        if k % 10 == 0:
            armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            veh.sendto(mav.heartbeat_encode(2, 3, armed, 0, 4).pack(mav), dest)  # ArduCopter STABILIZE
        time.sleep(0.001)
    # the GCS got the vehicle's packets and answers through the recorder
    data, via = gcs.recvfrom(2048)
    assert data[0] in (0xFD, 0xFE)
    gcs.sendto(gmav.manual_control_encode(1, 100, -200, 500, 0, 0).pack(gmav), via)
    got = veh.recv(2048)
    assert got[0] == 0xFD
    assert _wait(lambda: rec.stats.packets >= 2 * n + n // 10 + 1)
    rec.stop()
    thread.join(5.0)
    assert not thread.is_alive()

    log = read_log(out)
    assert log.meta["vehicle_system_id"] == 1 and log.meta["time_base"] == "vehicle clock"
    r = log.series["roll_rad"]
    np.testing.assert_allclose(r.t_s, 0.01 * np.arange(n), atol=1e-9)
    np.testing.assert_array_equal(r.v, np.array(sent_roll, dtype=np.float32).astype(float))
    np.testing.assert_allclose(log.series["x_ned_m"].v, np.float32(0.01) * np.arange(n), rtol=1e-6)
    assert log.segments and log.segments[0].mode == "STABILIZE" and log.segments[0].armed
    # MANUAL_CONTROL from the GCS was recorded too, and mapped through the stick map
    assert log.meta["messages"]["MANUAL_CONTROL"] == 1
    assert log.series["thrust_ref_norm"].v[0] == pytest.approx(0.5)
    assert log.series["pitch_ref_rad"].v[0] < 0  # x > 0 is stick forward: nose down
    assert log.series["roll_ref_rad"].v[0] < 0  # y < 0 is stick left

    # pymavlink's own reader sees the same packets and the same time stamps
    m = mavutil.mavlink_connection(str(out))
    counts, stamps = {}, []
    while (msg := m.recv_match()) is not None:
        counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
        stamps.append(msg._timestamp)
    assert counts["ATTITUDE"] == n and counts["LOCAL_POSITION_NED"] == n and counts["MANUAL_CONTROL"] == 1
    assert all(np.diff(stamps) >= 0) and abs(stamps[0] - time.time()) < 3600


def test_refuses_to_overwrite(tmp_path):
    out = tmp_path / "x.tlog"
    out.write_bytes(b"keep")
    with pytest.raises(FileExistsError, match="refusing"):
        Recorder("udpin:127.0.0.1:0", out)
    assert out.read_bytes() == b"keep"
    r = subprocess.run([sys.executable, "-m", "ground.cli", "record", "--connect", "udpin:127.0.0.1:0",
                        "--out", str(out)], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 1 and "--force" in r.stderr and out.read_bytes() == b"keep"


def _start_cli_recorder(out: Path, *extra: str) -> tuple[subprocess.Popen, tuple[str, int]]:
    proc = subprocess.Popen([sys.executable, "-m", "ground.cli", "record", "--connect", "udpin:127.0.0.1:0",
                             "--out", str(out), *extra], stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, cwd=REPO)
    line = proc.stderr.readline()  # "recording HOST:PORT -> OUT"
    assert line.startswith("recording "), line
    return proc, _addr(line.split()[1])


def test_sigkill_loses_at_most_0p2_s(tmp_path):
    out = tmp_path / "killed.tlog"
    proc, dest = _start_cli_recorder(out, "--quiet")
    veh, mav = _udp(), _mav(1)
    sent: list[tuple[float, int]] = []
    t0 = time.monotonic()
    try:
        k = 0
        while time.monotonic() - t0 < 1.5:  # 100 Hz for 1.5 s, then kill while still sending
            veh.sendto(mav.attitude_encode(10 * k, 0.0, 0.0, 0.0, 0, 0, 0).pack(mav), dest)
            sent.append((time.monotonic(), 10 * k))
            k += 1
            time.sleep(0.01)
        t_kill = time.monotonic()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(10)
        proc.stderr.close()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    log = read_log(out)
    last_ms = round(log.series["roll_rad"].t_s[-1] * 1000)
    must_have = max(ms for t, ms in sent if t <= t_kill - 0.2)
    assert last_ms >= must_have, f"lost {(sent[-1][1] - last_ms) / 1000:.3f} s"
    # still a valid tlog for pymavlink
    m = mavutil.mavlink_connection(str(out))
    n = 0
    while m.recv_match() is not None:
        n += 1
    assert n >= len([1 for t, _ in sent if t <= t_kill - 0.2])


def test_sigterm_flushes_and_prints_summary(tmp_path):
    out = tmp_path / "term.tlog"
    proc, dest = _start_cli_recorder(out, "--json", "--quiet")
    veh, mav = _udp(), _mav(1)
    size = 0
    for k in range(20):
        pkt = mav.attitude_encode(10 * k, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6).pack(mav)
        size += 8 + len(pkt)
        veh.sendto(pkt, dest)
        time.sleep(0.002)
    assert _wait(lambda: out.stat().st_size >= size)  # on disk before any signal: periodic flush
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0
    import json

    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["packets"] == 20 and summary["messages"] == {"ATTITUDE": 20}
    assert len(read_log(out).series["roll_rad"].t_s) == 20
