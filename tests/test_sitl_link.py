"""The links and the seams around the emulator: the in-memory link's datagram semantics, the
lockstep client the tests fly with, byte-identical logs of an interactive lockstep flight,
the model capability Protocols, and the emulator's independence of the ground package."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from models.loader import bundled_model_path, default_model_path, load_model
from models.vehicle import Reanchorable, RotorLimited, Serializable, TakesEffects, VehicleModel
from sitl.link import Link, MemoryLink, UdpLink
from sitl_support import (Gcs, LockstepConnection, Running, assert_seed_determines_log, make_emulator,
                          tlog_message_names)

REPO = Path(__file__).resolve().parents[1]
M = mavutil.mavlink


def heartbeat_bytes(sysid: int = 255) -> bytes:
    mv = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=190)
    return mv.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(mv)


# ---------------------------------------------------------------- MemoryLink
def test_both_links_are_links():
    udp = UdpLink(("127.0.0.1", 0))
    try:
        assert isinstance(udp, Link) and isinstance(MemoryLink(), Link)
        assert udp.local_addr[0] == "127.0.0.1" and udp.local_addr[1] > 0  # OS-assigned port
    finally:
        udp.close()


def test_memory_link_datagrams_peers_and_replies():
    link = MemoryLink()
    a, b = link.connect(), link.connect()
    assert a.peer != b.peer and link.peers == [] and link.poll() == []
    a.send(heartbeat_bytes(255))
    got = link.poll()
    assert [(i.msg.name, i.src_system, i.peer) for i in got] == [("HEARTBEAT", 255, a.peer)]
    assert link.peers == [a.peer] and link.stats.rx_datagrams == 1 and link.stats.rx_packets == 1
    link.send_bytes(b"to-all")  # None: every peer (only a has sent anything)
    link.send_bytes(b"to-b", b.peer)  # a reply to one peer, learned or not
    assert (a.recv(), a.recv(), b.recv(), b.recv()) == (b"to-all", None, b"to-b", None)
    # each datagram parsed on its own: half a frame is counted as truncated, never joined
    frame = heartbeat_bytes(254)
    b.send(frame[:7])
    b.send(frame[7:])
    assert link.poll() == [] and link.stats.rx_truncated >= 1
    assert b.peer not in link.peers  # nothing valid came from b
    # a target gets pushed telemetry before it has sent anything
    t = link.connect(target=True)
    link.send_bytes(b"push")
    assert t.recv() == b"push" and a.recv() == b"push"
    # a client that went away: sending to it is not an error, it receives nothing
    a.close()
    link.send_bytes(b"after", a.peer)
    assert link.stats.tx_errors == 0 and a.recv() is None


def test_memory_link_poll_is_bounded_and_full_queues_drop():
    link = MemoryLink(queue_datagrams=10)
    c = link.connect()
    for _ in range(12):
        c.send(heartbeat_bytes())
    assert link.stats.rx_dropped == 2
    assert len(link.poll(max_datagrams=4)) == 4 and len(link.poll()) == 6
    for k in range(12):
        link.send_bytes(bytes([k]), c.peer)
    assert c.pending == 10 and c.dropped == 2


# ---------------------------------------------------------------- lockstep client
def test_lockstep_connection_steps_only_when_receiving():
    emu = make_emulator()
    conn = LockstepConnection(emu)
    try:
        conn.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
        assert emu.clock.tick == 0  # nothing runs by itself: no thread, no wall clock
        got = {}
        while len(got) < 2:
            m = conn.recv_match(type=("COMMAND_ACK", "AUTOPILOT_VERSION"), blocking=True, timeout=1.0)
            got[m.get_type()] = m
        ack = got["COMMAND_ACK"]
        assert ack.command == M.MAV_CMD_REQUEST_MESSAGE and ack.result == M.MAV_RESULT_ACCEPTED
        assert ack.target_system == 255 and ack.target_component == 190
        assert got["AUTOPILOT_VERSION"].capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert emu.clock.tick == 1  # received, parsed and answered within the first tick
        # a timeout is simulated time: no reply to a message for another system in 0.5 s sim
        t0 = emu.clock.tick
        conn.mav.command_long_send(42, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
        assert conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5) is None
        assert emu.clock.tick - t0 == 200 and emu.vehicle.counters.wrong_target == 1
        # telemetry follows the simulated clock exactly: ATTITUDE at 50 Hz -> every 8 ticks
        times = [conn.recv_match(type="ATTITUDE", blocking=True, timeout=1.0).time_boot_ms for _ in range(4)]
        assert [b - a for a, b in zip(times, times[1:])] == [20, 20, 20]
    finally:
        conn.close()
        emu.close()


def _interactive_flight(tmp_path: Path, name: str, seed: int) -> bytes:
    """A GCS-driven lockstep flight: take off, fly sticks in ALT_HOLD, land; its tlog."""
    log = tmp_path / f"{name}.tlog"
    with Running(make_emulator(seed=seed, log=str(log))) as (emu, g):
        assert g.set_mode(4).result == 0 and g.arm().result == 0
        assert g.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0).result == 0
        g.wait("LOCAL_POSITION_NED", lambda m: m.z < -2.9, sim_s=10)
        assert g.set_mode(2).result == 0  # ALT_HOLD, sticks from the GCS
        sticks = lambda: g.mav.rc_channels_override_send(1, 1, 1700, 1400, 1500, 1550, 0, 0, 0, 0)
        g.fly_for(2.0, keep=sticks)
        assert g.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0).result == 0
        g.wait("HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, sim_s=20, keep=g.heartbeat)
        assert emu.handler_errors == 0
    return log.read_bytes()


def test_interactive_lockstep_flight_logs_are_byte_identical(tmp_path):
    assert_seed_determines_log(lambda name, seed: _interactive_flight(tmp_path, name, seed), 3, 50_000)
    names = tlog_message_names(tmp_path / "a.tlog")
    assert {"RC_CHANNELS_OVERRIDE", "COMMAND_LONG", "COMMAND_ACK", "ATTITUDE"} <= names  # both directions


def test_two_clients_of_one_emulator_each_get_their_replies():
    with Running(make_emulator()) as (emu, g):
        other = Gcs(emu, sysid=254)
        try:
            assert other.command(M.MAV_CMD_REQUEST_MESSAGE, 148).result == 0
            assert other.last.get("AUTOPILOT_VERSION") or other.wait("AUTOPILOT_VERSION")
            g.drain()
            assert g.command(M.MAV_CMD_GET_HOME_POSITION).target_system == 255
            assert {g.peer, other.peer} <= set(emu.link.peers)
        finally:
            other.close()


# ---------------------------------------------------------------- model capabilities
def test_model_capability_protocols():
    physics = load_model(bundled_model_path("physics_default"))
    hybrid = load_model(default_model_path())
    for m in (physics, hybrid):
        assert isinstance(m, VehicleModel) and isinstance(m, Serializable)
        assert isinstance(m, Reanchorable) and isinstance(m, TakesEffects)
    assert isinstance(physics, RotorLimited) and physics.rotor_speed_max_rad_s == physics.params.rotor_speed_max_rad_s
    assert not isinstance(hybrid, RotorLimited)  # no rotors: no SERVO_OUTPUT_RAW
    from test_sitl_flight import FirstOrderQuad

    bare = FirstOrderQuad()
    assert isinstance(bare, VehicleModel)
    assert not any(isinstance(bare, p) for p in (Serializable, RotorLimited, Reanchorable, TakesEffects))
    emu = make_emulator(model=str(bundled_model_path("physics_default")))
    try:
        assert emu.compose._rotor_max == physics.rotor_speed_max_rad_s and "M_MASS_KG" in emu.params.names
    finally:
        emu.close()


# ---------------------------------------------------------------- layering
def test_sitl_loads_no_ground_module(tmp_path):
    """Every sitl module imported, `python -m sitl --help`, and a short lockstep run writing a
    tlog: not one `ground` module loaded."""
    code = textwrap.dedent(f"""
        import importlib, pkgutil, runpy, sys
        import sitl
        for info in pkgutil.walk_packages(sitl.__path__, "sitl."):
            if info.name != "sitl.__main__":
                importlib.import_module(info.name)
        for argv in (["--help"], ["--lockstep", "--duration", "0.2", "--no-targets", "--bind", "127.0.0.1:0",
                                  "--log", {str(tmp_path / "x.tlog")!r}]):
            sys.argv = ["sitl", *argv]
            try:
                runpy.run_module("sitl", run_name="__main__")
            except SystemExit as e:
                assert not e.code, e.code
        print("GROUND:", sorted(m for m in sys.modules if m == "ground" or m.startswith("ground.")))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1] == "GROUND: []"
    assert "usage: mavquad sitl" in r.stdout and (tmp_path / "x.tlog").stat().st_size > 1000
    # and the source says the same: no import of ground anywhere in sitl/
    offenders = [str(p) for p in (REPO / "sitl").rglob("*.py")
                 if any(line.lstrip().startswith(("import ground", "from ground")) for line in p.read_text().splitlines())]
    assert offenders == []


def test_udp_link_replies_from_the_bound_port():
    import socket

    with Running(make_emulator(udp=True)) as (emu, g):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.settimeout(5.0)
        try:
            mv = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
            sock.sendto(mv.command_long_encode(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0).pack(mv),
                        emu.link.local_addr)
            rx = mavlink.MAVLink(None)
            for _ in range(200):
                data, addr = sock.recvfrom(65535)
                msgs = [m for m in rx.parse_buffer(data) or [] if m.get_type() == "COMMAND_ACK"]
                if msgs:
                    break
            assert msgs and msgs[0].target_system == 250
            assert addr == ("127.0.0.1", emu.link.local_addr[1])  # what clients expect
        finally:
            sock.close()
        assert math.isfinite(g.wait("ATTITUDE").roll)


@pytest.mark.parametrize("bad", [b"", b"\xfd", bytes(300)])
def test_memory_client_garbage_is_counted_not_raised(bad):
    emu = make_emulator()
    try:
        c = emu.link.connect()
        c.send(bad)
        emu.step()
        assert emu.handler_errors == 0 and emu.link.stats.rx_datagrams == 1
    finally:
        emu.close()
