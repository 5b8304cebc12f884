"""MAVLink 2 message signing (https://mavlink.io/en/guide/message_signing.html): the key,
the 48-bit timestamp and the check of incoming signatures.

A signed frame ends in 13 bytes: link id (1), timestamp (6, little-endian, 10 µs units since
2015-01-01 UTC) and the first 6 bytes of SHA-256(key + frame up to and including the
timestamp). Incoming frames are checked here rather than by pymavlink's parser because that
one records a stream's timestamp *before* checking the signature, so one forged packet with a
far-future timestamp would make every later genuine packet of that stream look like a replay.

Outgoing frames are signed by the packer (sitl/link.py) with this object's key and timestamp.
Pure bytes in, verdict out: no sockets, no pymavlink.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
import time
from enum import Enum
from pathlib import Path
from typing import Callable

SIGNATURE_LEN = 13
IFLAG_SIGNED = 0x01
STX_V2 = 0xFD
TS_UNITS_PER_S = 100_000
EPOCH_2015_UNIX_S = 1_420_070_400
NEW_STREAM_WINDOW = 60 * TS_UNITS_PER_S  # a new stream may start at most 1 min behind our clock
MAX_STREAMS = 4096  # only correctly signed frames create one; the bound is belt and braces
KEY_LEN = 32
_HEX_KEY = re.compile(r"^(0x)?[0-9a-fA-F]{64}$")


class SigningKeyError(ValueError):
    """A signing key file that cannot be used (the message names the file and why)."""


def key_from_text(text: str) -> bytes:
    """64 hex digits -> those 32 bytes; anything else is a passphrase -> SHA-256 of its UTF-8
    bytes (what MAVProxy's `signing setup PASSPHRASE` sends, so both ends agree)."""
    t = text.strip()
    if not t:
        raise ValueError("empty key")
    if _HEX_KEY.match(t):
        return bytes.fromhex(t[2:] if t.lower().startswith("0x") else t)
    return hashlib.sha256(t.encode("utf-8")).digest()


def load_key(path: str | Path) -> bytes:
    """The 32-byte secret in `path`: hex or passphrase text (first line), or exactly 32 raw
    bytes that are not text."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise SigningKeyError(f"signing key {p}: {e.strerror or e}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        if len(data) == KEY_LEN:
            return data
        raise SigningKeyError(f"signing key {p}: not text and not {KEY_LEN} raw bytes") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise SigningKeyError(f"signing key {p}: the file is empty (want 64 hex digits or a passphrase)")
    return key_from_text(lines[0])


def save_key(path: str | Path, key: bytes) -> None:
    """Write `key` as hex, readable by the owner only, atomically (a crash leaves the old key)."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    os.replace(tmp, p)


def unix_to_ts(unix_s: float) -> int:
    return max(0, int((unix_s - EPOCH_2015_UNIX_S) * TS_UNITS_PER_S))


class Verdict(str, Enum):
    SIGNED = "signed"  # correct signature, fresh timestamp
    UNSIGNED = "unsigned"
    BAD_SIGNATURE = "bad_signature"
    REPLAY = "replay"  # correct signature but a timestamp already seen (or far too old)


def is_signed_frame(frame: bytes) -> bool:
    return len(frame) > SIGNATURE_LEN + 12 and frame[0] == STX_V2 and bool(frame[2] & IFLAG_SIGNED)


class Signing:
    """Key, local timestamp and per-stream last timestamps of one signed link."""

    def __init__(self, key: bytes | None, link_id: int = 0, clock: Callable[[], float] = time.time):
        self.key = key
        self.link_id = link_id
        self._clock = clock
        self.timestamp = unix_to_ts(clock())
        self.streams: dict[tuple[int, int, int], int] = {}

    @property
    def active(self) -> bool:
        return self.key is not None

    def set_key(self, key: bytes | None, timestamp: int = 0) -> None:
        """New key (None: signing off). Streams seen under the old key start afresh."""
        self.key = key
        self.streams.clear()
        self.timestamp = max(self.timestamp, int(timestamp))
        if key is not None:  # not refreshed per tick while unsigned: catch up with the clock now
            self.refresh()

    def refresh(self) -> None:
        """Keep the outgoing timestamp at least at wall time (called once per tick): receivers
        accept a new stream only within a minute of their own clock."""
        self.timestamp = max(self.timestamp, unix_to_ts(self._clock()))

    def check(self, frame: bytes) -> Verdict:
        """Verdict on one whole received frame; a SIGNED verdict records its timestamp."""
        if self.key is None or not is_signed_frame(frame):
            return Verdict.UNSIGNED
        body = frame[:-6]
        if not hmac.compare_digest(hashlib.sha256(self.key + body).digest()[:6], frame[-6:]):
            return Verdict.BAD_SIGNATURE
        link_id = frame[-SIGNATURE_LEN]
        ts = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, frame[5], frame[6])  # link, source system, source component
        last = self.streams.get(stream)
        if last is not None:
            if ts <= last:
                return Verdict.REPLAY
        elif ts + NEW_STREAM_WINDOW < self.timestamp:
            return Verdict.REPLAY
        if last is None and len(self.streams) >= MAX_STREAMS:
            self.streams.pop(min(self.streams, key=self.streams.__getitem__))
        self.streams[stream] = ts
        self.timestamp = max(self.timestamp, ts)
        return Verdict.SIGNED
