"""MAVLink over UDP: the only module of sitl/ that imports pymavlink.

One socket, bound to the vehicle's port, receives from every peer and also sends: pushed
telemetry to the configured targets (ground stations on 14550, MAVSDK-style APIs on 14540,
as PX4 SITL does) and replies to every peer that has sent a valid packet (learned peers).
Replies therefore come from the bound port, which is what clients expect.

Each datagram is parsed on its own (UDP carries whole packets): bytes left over at its end
are a truncated frame and counted, never carried into the next datagram. Garbage, bad CRCs
and unknown message ids are counted in `stats`, never raised.

With MAVLink 2 signing (sitl/signing.py) every received packet carries its verdict (signed,
unsigned, bad signature, replay) for the emulator's access policy to act on, outgoing packets
are signed; ground/tlog.py strips signatures from whatever is logged.
"""

from __future__ import annotations

import errno
import socket
from dataclasses import dataclass, field
from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.codec import Msg
from sitl.signing import Signing, Verdict, is_signed_frame

Peer = tuple[str, int]
SCRIPT_PEER: Peer = ("script", 0)


class Inbound(NamedTuple):
    msg: Msg
    src_system: int
    src_component: int
    peer: Peer
    raw: bytes  # the packet as received (the log writer strips a signature)
    auth: Verdict = Verdict.UNSIGNED


@dataclass
class LinkStats:
    rx_datagrams: int = 0
    rx_packets: int = 0
    rx_bad_crc: int = 0
    rx_bad_data: int = 0  # garbage bytes, unknown ids, undecodable payloads
    rx_truncated: int = 0
    tx_packets: int = 0
    tx_errors: int = 0
    peers_learned: int = 0
    by_name: dict[str, int] = field(default_factory=dict)

    @property
    def rx_rejected(self) -> int:
        return self.rx_bad_crc + self.rx_bad_data + self.rx_truncated


def message_id(name: str) -> int | None:
    """MAVLink id of a message name (None when this dialect does not know it)."""
    cls = getattr(mavlink, f"MAVLink_{name.lower()}_message", None)
    return getattr(cls, "id", None) if cls is not None else None


def message_name(msg_id: int) -> str | None:
    cls = mavlink.mavlink_map.get(int(msg_id))
    return cls.msgname if cls is not None else None


_CHAR_FIELD_MESSAGES = frozenset(
    name for name in (getattr(c, "msgname", None) for c in mavlink.mavlink_map.values())
    if name and "char" in getattr(mavlink, f"MAVLink_{name.lower()}_message").fieldtypes)


class Packer:
    """Msg -> wire bytes from (system, component); MAVLink 2 unless asked for 1; signed with
    `signing`'s key and timestamp while it has a key (MAVLink 1 cannot be signed)."""

    def __init__(self, system_id: int, component_id: int = 1, mavlink_version: int = 2,
                 signing: Signing | None = None):
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._v1 = mavlink_version == 1
        self._encoders: dict = {}
        self.signing = signing

    def pack(self, msg: Msg) -> bytes:
        fields = msg.fields
        if msg.name in _CHAR_FIELD_MESSAGES:  # pymavlink wants bytes for char[] fields
            fields = {k: (v.encode("ascii", "replace") if isinstance(v, str) else v) for k, v in fields.items()}
        enc = self._encoders.get(msg.name)
        if enc is None:
            enc = self._encoders[msg.name] = getattr(self._mav, f"{msg.name.lower()}_encode")
        m = enc(**fields)
        sig = self.signing
        if sig is None:
            return m.pack(self._mav, force_mavlink1=self._v1)
        st = self._mav.signing  # pymavlink signs while sign_outgoing; we own key and clock
        st.secret_key = sig.key
        st.sign_outgoing = sig.key is not None and not self._v1
        st.link_id = sig.link_id
        st.timestamp = sig.timestamp
        data = m.pack(self._mav, force_mavlink1=self._v1)
        sig.timestamp = st.timestamp
        return data


def _to_msg(m) -> Msg:
    d = m.to_dict()
    d.pop("mavpackettype", None)
    return Msg(m.get_type(), d)


class Parser:
    """Wire bytes -> [(Msg, src_system, src_component, raw)], counting what it rejects.
    Signatures are not checked here (see UdpLink.poll and sitl/signing.py)."""

    def __init__(self, stats: LinkStats):
        self.stats = stats
        self._mav = self._new()

    @staticmethod
    def _new():
        m = mavlink.MAVLink(None)
        m.robust_parsing = True
        return m

    def parse(self, data: bytes) -> list[tuple[Msg, int, int, bytes]]:
        out = []
        st = self.stats
        try:
            msgs = self._mav.parse_buffer(data) or []
        except Exception:  # a pymavlink decode bug on hostile input must not escape
            st.rx_bad_data += 1
            self._mav = self._new()
            return out
        for m in msgs:
            if isinstance(m, mavlink.MAVLink_bad_data):
                if "CRC" in str(getattr(m, "reason", "")).upper():
                    st.rx_bad_crc += 1
                else:
                    st.rx_bad_data += 1
                continue
            st.rx_packets += 1
            name = m.get_type()
            st.by_name[name] = st.by_name.get(name, 0) + 1
            try:
                out.append((_to_msg(m), m.get_srcSystem(), m.get_srcComponent(), bytes(m.get_msgbuf())))
            except Exception:
                st.rx_bad_data += 1
        if self._mav.buf_len() > 0:  # a frame cut short by the end of the datagram
            st.rx_truncated += 1
            self._mav = self._new()
        return out


class UdpLink:
    """Implements the link interface the emulator uses: poll(), send(), peers, stats."""

    def __init__(self, bind: Peer, targets: tuple[Peer, ...] = (), system_id: int = 1, component_id: int = 1,
                 mavlink_version: int = 2, max_peers: int = 32, rcvbuf_bytes: int = 4 << 20,
                 signing: Signing | None = None):
        self.stats = LinkStats()
        self.signing = signing
        self.packer = Packer(system_id, component_id, mavlink_version, signing)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf_bytes)
        except OSError:
            pass
        self.sock.bind(bind)
        self.sock.setblocking(False)
        self.local_addr: Peer = self.sock.getsockname()
        self.targets: list[Peer] = [self._resolve(t) for t in targets]
        self.max_peers = max_peers
        self._learned: dict[Peer, int] = {}  # peer -> last datagram counter (LRU when full)
        self._parsers: dict[Peer, Parser] = {}
        self.peers: list[Peer] = list(dict.fromkeys(self.targets))

    @staticmethod
    def _resolve(p: Peer) -> Peer:
        host, port = p
        try:
            host = socket.gethostbyname(host)
        except OSError:
            pass
        return (host, int(port))

    def _learn(self, peer: Peer) -> None:
        if peer in self._learned:
            self._learned[peer] = self.stats.rx_datagrams
            return
        if len(self._learned) >= self.max_peers:
            oldest = min(self._learned, key=self._learned.__getitem__)
            del self._learned[oldest]
            self._parsers.pop(oldest, None)
        self._learned[peer] = self.stats.rx_datagrams
        self.stats.peers_learned += 1
        self.peers = list(dict.fromkeys(self.targets + list(self._learned)))

    def _parser(self, peer: Peer) -> Parser:
        p = self._parsers.get(peer)
        if p is None:
            p = self._parsers[peer] = Parser(self.stats)
        return p

    def poll(self, max_datagrams: int = 64) -> list[Inbound]:
        """What has arrived, without blocking. Bounded (64 a tick = 25 600/s at 400 Hz, far
        above any real client; ~1.5 ms of parsing) so a flood cannot stall a tick; the rest
        waits in the socket buffer for the next ticks."""
        out: list[Inbound] = []
        for _ in range(max_datagrams):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # ICMP from a target nobody listens on: normal
                continue
            except OSError as e:
                if e.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
                    break
                continue
            self.stats.rx_datagrams += 1
            peer = (addr[0], addr[1])
            got = self._parser(peer).parse(data)
            if got:
                self._learn(peer)
            for m, s, c, raw in got:
                if self.signing is not None and is_signed_frame(raw):
                    out.append(Inbound(m, s, c, peer, raw, self.signing.check(raw)))
                else:
                    out.append(Inbound(m, s, c, peer, raw))
        return out

    def inject(self, data: bytes, peer: Peer = SCRIPT_PEER) -> list[Inbound]:
        """Parse bytes as if received from `peer` (scripted input; the peer is not learned)."""
        return [Inbound(m, s, c, peer, raw) for m, s, c, raw in self._parser(peer).parse(data)]

    def pack(self, msg: Msg) -> bytes:
        return self.packer.pack(msg)

    def send(self, msg: Msg, peer: Peer | None = None) -> bytes:
        """Send to one peer, or to every target and learned peer; returns the packet."""
        data = self.packer.pack(msg)
        self.send_bytes(data, peer)
        return data

    def send_bytes(self, data: bytes, peer: Peer | None = None) -> None:
        for p in (self.peers if peer is None else (peer,)):
            if p == SCRIPT_PEER:
                continue
            try:
                self.sock.sendto(data, p)
                self.stats.tx_packets += 1
            except OSError:
                self.stats.tx_errors += 1

    def close(self) -> None:
        self.sock.close()


def complete_fields(name: str, fields: dict) -> dict:
    """`fields` with every field of message `name` present (missing numbers 0, arrays of 0,
    strings empty): scripts only spell out what matters. Raises KeyError for unknown names."""
    cls = getattr(mavlink, f"MAVLink_{name.lower()}_message", None)
    if cls is None:
        raise KeyError(f"unknown MAVLink message {name!r}")
    out = dict(fields)
    unknown = set(out) - set(cls.fieldnames)
    if unknown:
        raise KeyError(f"{name} has no field {sorted(unknown)[0]!r}")
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))  # pymavlink: wire order
    for fname, ftype in zip(cls.fieldnames, cls.fieldtypes):  # definition order
        alen = lengths[fname]
        if fname in out:
            continue
        if ftype == "char":
            out[fname] = ""
        elif alen:
            out[fname] = [0] * alen
        else:
            out[fname] = 0
    return out
