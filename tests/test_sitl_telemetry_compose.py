"""Every telemetry stream's wire-order values (the hot path) frame into the same message as its
named form (REQUEST_MESSAGE, tests), and a tick's telemetry reaches a peer in whole packets."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from models.loader import bundled_model_path
from sitl.config import Noise
from sitl.link import MAX_DATAGRAM_BYTES, MemoryLink
from sitl.telemetry import STREAM_NAMES
from sitl.wire import WirePacker
from sitl_support import LockstepConnection, make_emulator

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from bench_sitl import hover  # noqa: E402  (GUIDED at 5 m by direct calls)


def _decoded(name: str, data: bytes) -> dict:
    m = mavlink.MAVLink(None).parse_char(data)
    assert m is not None and m.get_type() == name
    return {k: getattr(m, k) for k in m.get_fieldnames()}


@pytest.mark.parametrize("model", ["physics", "hybrid"])
def test_values_and_named_message_frame_alike(model):
    # no noise: each call draws afresh, so only a noiseless run can be composed twice alike
    emu = make_emulator(model=str(bundled_model_path(f"{model}_default")), noise=Noise(0.0, 0.0, 0.0))
    hover(emu)
    emu.run(1.5)
    assert emu.vehicle.state.pos_ned_m[2] < -1.0  # flying: nothing in the messages is at its zero
    v, s = emu.vehicle, emu.vehicle.state
    clk = emu.clock
    for name in STREAM_NAMES:
        if name == "SERVO_OUTPUT_RAW" and not s.rotor_rad_s:
            continue
        fast = WirePacker(1).pack_values(name, emu.compose.values[name](v, s, s.euler_rad, clk.time_ms, clk.time_us))
        named = WirePacker(1).pack(name, emu.build(name).fields)
        assert fast == named, name
        assert _decoded(name, fast).keys() >= emu.build(name).fields.keys()
    emu.close()


def test_a_tick_of_telemetry_shares_datagrams_that_end_on_packet_boundaries():
    emu = make_emulator()
    conn = LockstepConnection(emu, target=True)
    conn.step(0.0025)  # tick 1: every stream once
    datagrams = []
    while (d := conn.client.recv()) is not None:
        datagrams.append(d)
    p = mavlink.MAVLink(None)
    names = []
    for d in datagrams:
        assert len(d) <= MAX_DATAGRAM_BYTES
        got = p.parse_buffer(d) or []
        assert got and p.buf_len() == 0
        names += [m.get_type() for m in got]
    assert set(names) >= set(STREAM_NAMES) - {"SERVO_OUTPUT_RAW"}
    assert len(datagrams) < len(names)  # shared, not one a packet
    st = emu.link.stats
    assert st.tx_packets == len(names) and st.tx_datagrams == len(datagrams)
    emu.close()


def test_frames_over_the_size_limit_split_on_boundaries():
    link = MemoryLink()
    client = link.connect()
    frames = [bytes([0xFD]) + bytes([i]) * 299 for i in range(10)]  # 10 x 300 bytes
    link.send_frames(frames, client.peer)
    got = []
    while (d := client.recv()) is not None:
        got.append(d)
    assert all(len(d) <= MAX_DATAGRAM_BYTES for d in got) and len(got) == 3
    assert b"".join(got) == b"".join(frames)
    assert link.stats.tx_packets == 10 and link.stats.tx_datagrams == 3


def test_pymavlink_udp_reads_every_packet_of_shared_datagrams():
    """mavutil's UDP connection (what MAVProxy and pymavlink scripts use) takes one datagram
    per read and keeps the rest of its packets for the next reads: nothing is lost."""
    from pymavlink import mavutil

    from sitl.config import Endpoint, SitlConfig
    from sitl.emulator import Emulator

    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    port = gcs.port.getsockname()[1]
    emu = Emulator(SitlConfig(bind=Endpoint("127.0.0.1", 0), targets=(Endpoint("127.0.0.1", port),), lockstep=True))
    try:
        for _ in range(800):  # 2 simulated seconds, stepped here: the socket buffer holds them all
            emu.step()
        got = []
        while (m := gcs.recv_match(blocking=False)) is not None:
            if m.get_type() != "BAD_DATA":
                got.append(m)
        assert emu.link.stats.tx_datagrams < emu.link.stats.tx_packets  # datagrams were shared
        assert len(got) == emu.link.stats.tx_packets
        seqs = [m.get_seq() for m in got]
        assert all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:]))
    finally:
        emu.close()
        gcs.close()
