"""MAVLink links: the module of sitl/ that speaks pymavlink (tlog.py borrows only its CRC).

`Link` is what the emulator uses: whole datagrams in, parsed per peer, bytes out. Two
implement it: `UdpLink` (one socket bound to the vehicle's port, receiving from every peer
and sending pushed telemetry to the configured targets - ground stations on 14550,
MAVSDK-style APIs on 14540, as PX4 SITL does - and replies to every peer that has sent a
valid packet, from the bound port, which is what clients expect) and `MemoryLink` (the same
semantics in process: a test holds a client endpoint and steps the emulator in lockstep).

Each datagram is parsed on its own (UDP carries whole packets): bytes left over at its end
are a truncated frame and counted, never carried into the next datagram. Garbage, bad CRCs
and unknown message ids are counted in `stats`, never raised.

`Packer` encodes (and with MAVLink 2 signing, sitl/signing.py, signs) what the emulator
sends; the emulator checks the signature of what arrives and its access policy acts on the
verdict; sitl/tlog.py strips signatures from whatever is logged.
"""

from __future__ import annotations

import errno
import select
import socket
from collections import deque
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol, runtime_checkable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.codec import Msg
from sitl.signing import Signing, Verdict
from sitl.wire import WirePacker

Peer = tuple[str, int]
SCRIPT_PEER: Peer = ("script", 0)
# A datagram carries whole MAVLink frames, as ArduPilot's UDP ports do (AP_HAL packetise:
# datagrams end on packet boundaries), and stays under Ethernet's 1500-byte MTU less the IPv4
# and UDP headers (1472) so it never fragments on a real network.
MAX_DATAGRAM_BYTES = 1400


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
    rx_dropped: int = 0  # datagrams lost to a full receive queue (memory link; UDP's kernel counts its own)
    tx_packets: int = 0  # MAVLink packets sent
    tx_datagrams: int = 0  # what carried them: a tick's telemetry to one peer shares datagrams
    tx_errors: int = 0  # datagrams the transport refused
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
    `signing`'s key and timestamp while it has a key (MAVLink 1 cannot be signed).

    One sequence number per sender, advanced by every packet (as pymavlink's `send` does;
    ground stations count link loss from its gaps), on every path. Unsigned MAVLink 2 frames
    come from sitl.wire's precompiled layouts (the same bytes, a fraction of the cost);
    MAVLink 1 and signed frames from pymavlink."""

    def __init__(self, system_id: int, component_id: int = 1, mavlink_version: int = 2,
                 signing: Signing | None = None):
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._v1 = mavlink_version == 1
        self._encoders: dict = {}
        self.signing = signing
        self.wire = WirePacker(system_id, component_id)  # its .seq is this sender's sequence

    @property
    def fast(self) -> bool:
        """True while packets are unsigned MAVLink 2 (sitl.wire's layouts serve them)."""
        return not self._v1 and (self.signing is None or self.signing.key is None)

    def pack(self, msg: Msg) -> bytes:
        if self.fast:
            return self.wire.pack(msg.name, msg.fields)
        self._mav.seq = self.wire.seq
        data = self._pack_pymavlink(msg)
        self.wire.seq = (self.wire.seq + 1) & 0xFF
        return data

    def _pack_pymavlink(self, msg: Msg) -> bytes:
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
    Signatures are not checked here (the emulator does, with sitl/signing.py)."""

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


@runtime_checkable
class Link(Protocol):
    """What the emulator needs of a link: datagrams in (parsed, per peer), bytes out.

    Packing, signing and the access policy are the emulator's; a link only moves whole
    datagrams, frames them with one parser per peer, and keeps the peer list: the configured
    targets plus every peer that has sent a valid packet (learned, least recently heard
    dropped first when `max_peers` are known)."""

    stats: LinkStats
    peers: list[Peer]  # targets + learned peers: where pushed telemetry goes (a new list on change, never edited)
    local_addr: Peer  # where clients reach us (shown to the user)

    def poll(self, max_datagrams: int = 64) -> list[Inbound]:
        """What has arrived, without blocking (at most max_datagrams datagrams)."""
        ...

    def inject(self, data: bytes, peer: Peer = SCRIPT_PEER) -> list[Inbound]:
        """Parse bytes as if received from `peer` (scripted input; the peer is not learned)."""
        ...

    def send_bytes(self, data: bytes, peer: Peer | None = None) -> None:
        """Send one datagram to `peer`, or to every peer when None (SCRIPT_PEER: nowhere)."""
        ...

    def send_frames(self, frames: list[bytes], peer: Peer) -> None:
        """Send whole frames to one peer, several to a datagram (never one split across two)."""
        ...

    def close(self) -> None: ...


class DatagramLink:
    """The peer bookkeeping and framing shared by every Link; a transport supplies
    `_recv_datagram()` (one datagram or None, never blocking) and `_transmit(data, peer)`."""

    def __init__(self, targets: tuple[Peer, ...] = (), max_peers: int = 32):
        self.stats = LinkStats()
        self.targets: list[Peer] = list(targets)
        self.max_peers = max_peers
        self._learned: dict[Peer, int] = {}  # peer -> last datagram counter (LRU when full)
        self._parsers: dict[Peer, Parser] = {}
        self.peers: list[Peer] = list(dict.fromkeys(self.targets))

    def _recv_datagram(self) -> tuple[bytes, Peer] | None:
        raise NotImplementedError

    def _transmit(self, data: bytes, peer: Peer) -> None:
        """Send one datagram; raises OSError when it could not be sent."""
        raise NotImplementedError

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
        waits in the transport's buffer for the next ticks."""
        out: list[Inbound] = []
        for _ in range(max_datagrams):
            got = self._recv_datagram()
            if got is None:
                break
            data, peer = got
            self.stats.rx_datagrams += 1
            msgs = self._parser(peer).parse(data)
            if msgs:
                self._learn(peer)
            out.extend(Inbound(m, s, c, peer, raw) for m, s, c, raw in msgs)
        return out

    def inject(self, data: bytes, peer: Peer = SCRIPT_PEER) -> list[Inbound]:
        """Parse bytes as if received from `peer` (scripted input; the peer is not learned)."""
        return [Inbound(m, s, c, peer, raw) for m, s, c, raw in self._parser(peer).parse(data)]

    def send_bytes(self, data: bytes, peer: Peer | None = None) -> None:
        if peer is not None:
            self._send_one(data, peer)
            return
        for p in self.peers:
            self._send_one(data, p)

    def send_frames(self, frames: list[bytes], peer: Peer) -> None:
        """Whole MAVLink frames to one peer in as few datagrams as fit MAX_DATAGRAM_BYTES,
        each ending on a frame boundary (the telemetry path: one sendto per peer per tick)."""
        if sum(map(len, frames)) <= MAX_DATAGRAM_BYTES:
            self._send_one(b"".join(frames), peer, len(frames))
            return
        chunk: list[bytes] = []
        size = 0
        for f in frames:
            if chunk and size + len(f) > MAX_DATAGRAM_BYTES:
                self._send_one(b"".join(chunk), peer, len(chunk))
                chunk, size = [], 0
            chunk.append(f)
            size += len(f)
        self._send_one(b"".join(chunk), peer, len(chunk))

    def _send_one(self, data: bytes, peer: Peer, packets: int = 1) -> None:
        if peer == SCRIPT_PEER:
            return
        try:
            self._transmit(data, peer)
            self.stats.tx_packets += packets
            self.stats.tx_datagrams += 1
        except OSError:
            self.stats.tx_errors += 1

    def close(self) -> None:
        pass


class UdpLink(DatagramLink):
    """One UDP socket bound to the vehicle's port: receives from every peer and also sends
    (pushed telemetry to the targets, replies to learned peers), so replies come from the
    bound port, which is what clients expect."""

    def __init__(self, bind: Peer, targets: tuple[Peer, ...] = (), max_peers: int = 32,
                 rcvbuf_bytes: int = 4 << 20):
        super().__init__(tuple(self._resolve(t) for t in targets), max_peers)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf_bytes)
        except OSError:
            pass
        self.sock.bind(bind)
        self.sock.setblocking(False)
        self.local_addr: Peer = self.sock.getsockname()
        # most ticks nothing has arrived: a zero-timeout poll says so in ~0.3 us, where a
        # recvfrom that raises BlockingIOError takes ~0.8 us (and 2-3 us of a 25 us tick in the loop)
        self._poller = None
        if hasattr(select, "poll"):
            self._poller = select.poll()
            self._poller.register(self.sock, select.POLLIN)

    def poll(self, max_datagrams: int = 64) -> list[Inbound]:
        if self._poller is not None and not self._poller.poll(0):
            return []
        return super().poll(max_datagrams)

    @staticmethod
    def _resolve(p: Peer) -> Peer:
        host, port = p
        try:
            host = socket.gethostbyname(host)
        except OSError:
            pass
        return (host, int(port))

    def _recv_datagram(self) -> tuple[bytes, Peer] | None:
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return None
            except ConnectionRefusedError:  # ICMP from a target nobody listens on: normal
                continue
            except OSError as e:
                if e.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
                    return None
                continue
            return data, (addr[0], addr[1])

    def _transmit(self, data: bytes, peer: Peer) -> None:
        self.sock.sendto(data, peer)

    def close(self) -> None:
        self.sock.close()


MEMORY_HOST = "memory"


class MemoryLink(DatagramLink):
    """An in-process link: no sockets, no threads, nothing leaves the process. Each
    `connect()` gives a client endpoint (a peer named ("memory", n)) that a test or another
    component holds: what it `send`s is one datagram to the vehicle, what the vehicle sends
    it waits in the client's queue for `recv`. Datagram semantics are UDP's: whole packets,
    a full receive queue drops what arrives (counted), a closed client receives nothing."""

    def __init__(self, max_peers: int = 32, queue_datagrams: int = 1 << 16):
        super().__init__((), max_peers)
        self.local_addr: Peer = (MEMORY_HOST, 0)
        self.queue_datagrams = queue_datagrams
        self._inbox: deque[tuple[bytes, Peer]] = deque()
        self._clients: dict[Peer, MemoryClient] = {}
        self._next = 1

    def connect(self, target: bool = False) -> "MemoryClient":
        """A new client endpoint. target=True pushes telemetry to it before it has sent
        anything (as a configured UDP target); otherwise it is learned from its first packet."""
        peer = (MEMORY_HOST, self._next)
        self._next += 1
        client = self._clients[peer] = MemoryClient(self, peer)
        if target:
            self.targets.append(peer)
            self.peers = list(dict.fromkeys(self.targets + list(self._learned)))
        return client

    def _deliver(self, data: bytes, peer: Peer) -> None:
        if len(self._inbox) >= self.queue_datagrams:
            self.stats.rx_dropped += 1
            return
        self._inbox.append((bytes(data), peer))

    def _recv_datagram(self) -> tuple[bytes, Peer] | None:
        return self._inbox.popleft() if self._inbox else None

    def _transmit(self, data: bytes, peer: Peer) -> None:
        client = self._clients.get(peer)
        if client is not None:  # a peer that went away: sent into the void, as UDP
            client._queue(data)

    def close(self) -> None:
        for c in list(self._clients.values()):
            c.closed = True
        self._clients.clear()
        self._inbox.clear()


class MemoryClient:
    """The test's end of a MemoryLink. `send(bytes)` is one datagram to the vehicle; `recv()`
    one datagram from it (None when none is waiting; it never blocks: stepping the emulator
    is what makes replies appear). Has `write`, so it is a pymavlink `MAVLink` object's file:
    `mavlink.MAVLink(client, srcSystem=255).command_long_send(...)` sends through it."""

    def __init__(self, link: MemoryLink, peer: Peer):
        self.link = link
        self.peer = peer
        self.closed = False
        self.dropped = 0  # datagrams lost to a full queue
        self._rx: deque[bytes] = deque()

    def send(self, data: bytes) -> None:
        if not self.closed:
            self.link._deliver(data, self.peer)

    write = send  # the file interface pymavlink's MAVLink.send uses

    def recv(self) -> bytes | None:
        return self._rx.popleft() if self._rx else None

    @property
    def pending(self) -> int:
        return len(self._rx)

    def _queue(self, data: bytes) -> None:
        if self.closed:
            return
        if len(self._rx) >= self.link.queue_datagrams:
            self.dropped += 1
            return
        self._rx.append(data)

    def close(self) -> None:
        self.closed = True
        self._rx.clear()
        self.link._clients.pop(self.peer, None)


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
