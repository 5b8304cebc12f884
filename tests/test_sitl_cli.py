"""`mavquad sitl` / `python -m sitl` as a user runs them."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

from pymavlink import mavutil

from ground.cli import main

REPO = Path(__file__).resolve().parents[1]


def test_cli_lockstep_run_json_and_log(tmp_path, capsys):
    log = tmp_path / "run.tlog"
    assert main(["sitl", "--lockstep", "--duration", "2", "--no-targets", "--bind", "127.0.0.1:0", "--json",
                 "--log", str(log), "--param", "SR_ATT_HZ=10", "--personality", "px4"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["t_s"] == 2.0 and out["ticks"] == 800 and out["handler_errors"] == 0
    m = mavutil.mavlink_connection(str(log))
    att = 0
    while (msg := m.recv_match()) is not None:
        att += msg.get_type() == "ATTITUDE"
        if msg.get_type() == "HEARTBEAT":
            assert msg.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
    assert att == 20  # 10 Hz for 2 s


def test_cli_errors_are_one_line(capsys):
    assert main(["sitl", "--param", "NO_SUCH=1", "--duration", "1", "--no-targets", "--bind", "127.0.0.1:0"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("mavquad sitl: error:") and "NO_SUCH" in err
    assert main(["sitl", "--list-params"]) == 0
    assert "RC_OVERRIDE_TIME" in capsys.readouterr().out


def test_python_m_sitl_is_a_mavlink_vehicle():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "--bind", f"127.0.0.1:{port}", "--no-targets",
                             "--speedup", "4", "--duration", "60"], cwd=REPO, stderr=subprocess.PIPE)
    try:
        g = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
        hb = None
        for _ in range(40):  # the process needs a moment to start
            g.mav.heartbeat_send(6, 8, 0, 0, 0)
            hb = g.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if hb is not None:
                break
        assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert hb.get_srcComponent() == 1
        g.close()
    finally:
        proc.terminate()
        proc.wait(10)
    assert b"listening on 127.0.0.1:" in proc.stderr.read()
