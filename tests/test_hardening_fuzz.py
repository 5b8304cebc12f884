"""Property-based fuzzing of the emulator (issue 7).

Message level (hypothesis): sequences of arbitrary MAVLink messages of every type the
vehicle accepts (`sitl.handlers.HANDLERS`; COMMAND_LONG/INT with every handled command), with
arbitrary field values (NaN, inf, extremes, wrong target ids), fed in process through the
link's parser and stepped in lockstep. Byte level: random bytes, valid frames with flipped
bits, truncated frames and bad CRCs sent as datagrams to an emulator in lockstep.

Every example asserts: no exception escapes a handler, the vehicle state stays finite, the
model never had to be reset, and telemetry keeps flowing (ATTITUDE reaches a telemetry sink with
finite values after each example). All in process over the in-memory link.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.link import SCRIPT_PEER  # replies to it are dropped, not sent
from sitl.commands import COMMANDS as _COMMANDS
from sitl.handlers import HANDLERS
from sitl_support import Running, make_emulator

HANDLED = tuple(sorted(HANDLERS))
DELIVERED: set[str] = set()  # message types the property test managed to encode and feed
COMMANDS = tuple(sorted(_COMMANDS))
SYSID = 1

_INT_BITS = {"int8_t": 8, "uint8_t": 8, "int16_t": 16, "uint16_t": 16, "int32_t": 32, "uint32_t": 32,
             "int64_t": 64, "uint64_t": 64}
_SPECIAL_FLOATS = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e38, -1e38, 3.4e38, 1e-45])


def _float(double: bool):
    width = 64 if double else 32
    return st.one_of(_SPECIAL_FLOATS, st.floats(width=width, allow_nan=True, allow_infinity=True),
                     st.floats(-10.0, 10.0, width=width))


def _int(ftype: str):
    bits = _INT_BITS[ftype]
    lo, hi = (0, 2**bits - 1) if ftype.startswith("u") else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
    return st.one_of(st.sampled_from(sorted({lo, hi, 0, 1, min(hi, 65535), min(hi, 65534)})), st.integers(lo, hi))


def _field(name: str, ftype: str, alen: int):
    if ftype == "char":
        return st.binary(max_size=alen or 16)
    if name in ("target_system", "target"):  # mostly us, sometimes broadcast or somebody else
        one = st.one_of(st.just(SYSID), st.just(0), _int(ftype))
    elif name == "target_component":
        one = st.one_of(st.just(1), st.just(0), _int(ftype))
    elif name == "command":
        one = st.one_of(st.sampled_from(COMMANDS), _int(ftype))
    elif ftype in ("float", "double"):
        one = _float(ftype == "double")
    else:
        one = _int(ftype)
    return st.lists(one, min_size=alen, max_size=alen) if alen else one


def _message(name: str):
    cls = getattr(mavlink, f"MAVLink_{name.lower()}_message")
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    fields = [_field(f, t, lengths[f]) for f, t in zip(cls.fieldnames, cls.fieldtypes)]
    return st.tuples(st.just(name), st.tuples(*fields))


MESSAGES = st.one_of(*(_message(n) for n in HANDLED))
# a source is usually a GCS, sometimes the vehicle's own sysid (a looped-back packet) or 0
SOURCES = st.sampled_from([(255, 190), (255, 190), (1, 1), (0, 0), (42, 1)])


def _finite(emu) -> bool:
    s = emu.vehicle.state
    return all(math.isfinite(v) for v in (*s.pos_ned_m, *s.vel_ned_m_s, *s.acc_ned_m_s2, *s.q_wxyz,
                                          *s.omega_frd_rad_s, s.thrust_n))


class Rig:
    """One lockstep emulator stepped by hand, pushing telemetry to a sink (a client endpoint
    of its in-memory link that is a telemetry target)."""

    def __init__(self):
        self.emu = make_emulator(system_id=SYSID)
        self.sink = self.emu.link.connect(target=True)
        self.packers = {}
        self.decoder = mavlink.MAVLink(None)
        self.decoder.robust_parsing = True
        v = self.emu.vehicle
        v.set_mode(v.pers.decode_mode(4))  # GUIDED, armed, taking off: the handlers have a vehicle to move
        v.arm(force=True)
        v.handle(v_takeoff(), 255, 190, SCRIPT_PEER)
        self.steps(400)

    def packer(self, src):
        p = self.packers.get(src)
        if p is None:
            p = self.packers[src] = mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
        return p

    def feed(self, name: str, values, src) -> bool:
        mv = self.packer(src)
        try:
            data = getattr(mavlink, f"MAVLink_{name.lower()}_message")(*values).pack(mv)
        except Exception:  # pymavlink cannot encode this combination (e.g. out-of-range struct)
            return False
        for inb in self.emu.link.inject(data, SCRIPT_PEER):
            self.emu._receive(inb)
        return True

    def steps(self, n: int) -> None:
        for _ in range(n):
            self.emu.step()

    def drain_attitude(self) -> list:
        """ATTITUDE messages that reached the sink since the last call."""
        out = []
        while (data := self.sink.recv()) is not None:
            if data[0] == 0xFD and data[7:10] != b"\x1e\x00\x00":  # MAVLink 2, not ATTITUDE (id 30): skip
                continue
            for m in self.decoder.parse_buffer(data) or []:
                if m.get_type() == "ATTITUDE":
                    out.append(m)
        return out

    def close(self) -> None:
        self.emu.close()
        self.sink.close()


def v_takeoff():
    from sitl.codec import Msg
    from sitl.link import complete_fields

    return Msg("COMMAND_LONG", complete_fields("COMMAND_LONG", {"target_system": SYSID, "target_component": 1,
                                                                "command": 22, "param7": 4.0}))


@pytest.fixture(scope="module")
def rig():
    r = Rig()
    yield r
    r.close()


@settings(max_examples=int(__import__("os").environ.get("FUZZ_N", "1500")), deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                 HealthCheck.data_too_large])
@given(batch=st.lists(st.tuples(MESSAGES, SOURCES, st.booleans()), min_size=1, max_size=12))
def test_arbitrary_messages_of_every_handled_type(rig, batch):
    emu = rig.emu
    errors0, resets0 = emu.handler_errors, emu.nonfinite_steps  # per example, so shrinking finds the culprit
    for (name, values), src, mission_first in batch:
        if mission_first and name.startswith("MISSION_ITEM"):  # items only count inside an upload
            rig.feed("MISSION_COUNT", (SYSID, 1, 3, 0, 0), (255, 190))
        if rig.feed(name, values, src):
            DELIVERED.add(name)
        rig.steps(2)
    rig.steps(40)  # 0.1 s of simulated time: 5 ATTITUDE at the default 50 Hz
    assert emu.handler_errors == errors0, emu.last_handler_error
    assert emu.nonfinite_steps == resets0
    assert _finite(emu)
    att = rig.drain_attitude()
    assert len(att) >= 4, "telemetry stopped"
    assert all(math.isfinite(x) for m in att for x in (m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed))


def test_fuzz_reached_every_handler():
    """The generator really delivered every handled type (guards against a strategy that
    silently fails to encode some message). Runs after the property test in this module."""
    if not DELIVERED:
        pytest.skip("needs test_arbitrary_messages_of_every_handled_type in the same run")
    assert set(HANDLED) <= DELIVERED, sorted(set(HANDLED) - DELIVERED)


# ---------------------------------------------------------------- byte level, over real UDP

def _valid_frames(mv) -> list[bytes]:
    q = [1.0, 0.0, 0.0, 0.0]
    return [mv.heartbeat_encode(6, 8, 0, 0, 0).pack(mv),
            mv.command_long_encode(SYSID, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mv),
            mv.set_attitude_target_encode(0, SYSID, 1, 7, q, 0, 0, 0, 0.5).pack(mv),
            mv.set_position_target_local_ned_encode(0, SYSID, 1, 1, 0, 1, 2, -3, 0, 0, 0, 0, 0, 0, 0, 0).pack(mv),
            mv.rc_channels_override_encode(SYSID, 1, 1500, 1500, 1500, 1500, 0, 0, 0, 0).pack(mv),
            mv.param_request_list_encode(SYSID, 1).pack(mv),
            mv.mission_count_encode(SYSID, 1, 2, 0).pack(mv),
            mv.mission_item_int_encode(SYSID, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 387000000, -91000000, 5, 0).pack(mv),
            mv.manual_control_encode(SYSID, 0, 0, 500, 0, 0).pack(mv)]


def _mutations(rng: np.random.Generator, frames: list[bytes], n: int):
    """(kind, datagram): random bytes, bit flips, truncation, bad CRC, concatenations."""
    for k in range(n):
        f = bytearray(frames[int(rng.integers(len(frames)))])
        kind = k % 6
        if kind == 0:
            yield "random", rng.integers(0, 256, int(rng.integers(1, 400)), dtype=np.uint8).tobytes()
        elif kind == 1:
            for _ in range(int(rng.integers(1, 4))):
                i = int(rng.integers(len(f)))
                f[i] ^= 1 << int(rng.integers(8))
            yield "bitflip", bytes(f)
        elif kind == 2:
            yield "truncated", bytes(f[:int(rng.integers(1, len(f)))])
        elif kind == 3:
            f[-1] ^= 0xFF
            yield "bad_crc", bytes(f)
        elif kind == 4:  # a valid frame glued to garbage and a half frame
            g = frames[int(rng.integers(len(frames)))]
            yield "concat", bytes(f) + rng.integers(0, 256, 7, dtype=np.uint8).tobytes() + g[: len(g) // 2]
        else:  # a length byte that lies
            f[1] = int(rng.integers(256))
            yield "bad_len", bytes(f)


def test_byte_level_fuzz():
    emu = make_emulator()
    with Running(emu) as (emu, g):
        sock = emu.link.connect()  # a second client: raw datagrams
        rng = np.random.default_rng(7)
        mv = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        frames = _valid_frames(mv)
        st_ = emu.link.stats
        before = emu.rejects()[0]
        kinds = {}
        try:
            for i, (kind, data) in enumerate(_mutations(rng, frames, 8000)):
                sock.send(data)
                kinds[kind] = kinds.get(kind, 0) + 1
                if i % 100 == 0:
                    g.heartbeat()
                    g.fly_for(0.05)  # keep reading telemetry while it is hammered
            g.drain()
            g.fly_for(1.0)
            att = [g.wait("ATTITUDE") for _ in range(5)]
            sys_status = g.wait("SYS_STATUS", sim_s=5.0)
        finally:
            sock.close()
        assert emu.handler_errors == 0, emu.last_handler_error
        assert emu.nonfinite_steps == 0 and _finite(emu)
        assert all(math.isfinite(m.roll) and math.isfinite(m.yaw) for m in att)
        # the rejects were seen and counted by kind, and reached the GCS
        assert st_.rx_bad_crc >= kinds["bad_crc"] // 2 and st_.rx_truncated > 0 and st_.rx_bad_data > 0
        assert emu.rejects()[0] - before > 1000
        assert sys_status.errors_comm > 1000 and sys_status.drop_rate_comm > 0
        # and the link still answers a command
        assert g.command(512, 148).result == 0


@pytest.mark.parametrize("kind", ["COMMAND_LONG", "COMMAND_INT"])
def test_get_message_interval_after_a_huge_interval(rig, kind):
    emu = rig.emu
    errors0 = emu.handler_errors
    if kind == "COMMAND_LONG":  # SET_MESSAGE_INTERVAL(ATTITUDE, 3e9 us), then GET_MESSAGE_INTERVAL(ATTITUDE)
        rig.feed(kind, (SYSID, 1, 511, 0, 30, 3e9, 0, 0, 0, 0, 0), (255, 190))
        rig.feed(kind, (SYSID, 1, 510, 0, 30, 0, 0, 0, 0, 0, 0), (255, 190))
    else:
        rig.feed(kind, (SYSID, 1, 0, 511, 0, 0, 30, 3e9, 0, 0, 0, 0, 0), (255, 190))
        rig.feed(kind, (SYSID, 1, 0, 510, 0, 0, 30, 0, 0, 0, 0, 0, 0), (255, 190))
    rig.steps(2)
    assert emu.handler_errors == errors0, emu.last_handler_error
