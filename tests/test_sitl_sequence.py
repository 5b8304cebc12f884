"""What the emulator sends carries one MAVLink sequence per sender, advancing by one per
packet (ground stations count link loss from its gaps), on the unsigned MAVLink 2 path,
the signed path and MAVLink 1; and every packet it sends is what pymavlink's own encoder
makes of the decoded message, byte for byte."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl import codec
from sitl.link import Packer
from sitl.signing import Signing
from sitl_support import LockstepConnection, make_emulator

KEY = bytes(range(32))


def _stream(emu, conn: LockstepConnection, sim_s: float) -> list[bytes]:
    """Datagrams the client receives over sim_s of lockstep, with a parameter download
    interleaved (replies share the telemetry's sequence)."""
    conn.mav.param_request_list_send(1, 1)
    conn.step(sim_s)
    out = []
    while (d := conn.client.recv()) is not None:
        out.append(d)
    return out


def _parse(datagrams: list[bytes], key: bytes | None = None):
    p = mavlink.MAVLink(None)
    if key is not None:
        p.signing.secret_key = key
    msgs = []
    for d in datagrams:
        got = p.parse_buffer(d) or []
        assert got, "a datagram carries at least one packet"
        assert p.buf_len() == 0, "a datagram ends on a packet boundary (no packet split across two)"
        assert not any(isinstance(m, mavlink.MAVLink_bad_data) for m in got), got
        msgs.extend(got)
    return msgs


def _assert_consecutive(msgs) -> None:
    seqs = [m.get_seq() for m in msgs if m.get_srcSystem() == 1]
    assert len(seqs) > 300  # more than one wrap of the 8-bit counter
    assert all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:])), seqs[:20]
    assert {m.get_type() for m in msgs} >= {"HEARTBEAT", "ATTITUDE", "PARAM_VALUE"}


def test_unsigned_stream_has_consecutive_sequence_numbers_and_repacks_byte_for_byte():
    emu = make_emulator()
    conn = LockstepConnection(emu, target=True)
    data = _stream(emu, conn, 2.0)
    msgs = _parse(data)
    _assert_consecutive(msgs)
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    assert b"".join(data) == b"".join(bytes(m.get_msgbuf()) for m in msgs)  # nothing between packets
    for m in msgs:  # pymavlink's encoder makes the same bytes of what it decoded
        raw = bytes(m.get_msgbuf())
        enc.seq = m.get_seq()
        assert m.pack(enc) == raw, m.get_type()
    emu.close()


def test_signed_stream_has_consecutive_sequence_numbers(tmp_path):
    kf = tmp_path / "key"
    kf.write_text(KEY.hex())
    emu = make_emulator(signing_key=str(kf))
    conn = LockstepConnection(emu, target=True)
    conn.setup_signing(KEY)
    msgs = _parse(_stream(emu, conn, 2.0), KEY)
    assert all(m.get_signed() for m in msgs)
    _assert_consecutive(msgs)
    emu.close()


def test_mavlink1_stream_has_consecutive_sequence_numbers():
    emu = make_emulator(mavlink_version=1)
    conn = LockstepConnection(emu, target=True)
    data = _stream(emu, conn, 2.0)
    assert all(d[0] == 0xFE for d in data)
    _assert_consecutive(_parse(data))
    emu.close()


@pytest.mark.parametrize("signed", [False, True])
def test_packer_sequence_advances_across_key_changes(signed):
    sig = Signing(KEY if signed else None)
    p = Packer(1, 1, 2, sig)
    seqs = [p.pack(codec.heartbeat(3, 0, 0, 3))[4]]
    sig.set_key(None if signed else KEY)  # switching paths keeps the one counter
    seqs += [p.pack(codec.heartbeat(3, 0, 0, 3))[4] for _ in range(2)]
    assert seqs == [0, 1, 2]
