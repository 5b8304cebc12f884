"""Fast, vectorised parsing of MAVLink telemetry logs (.tlog).

A tlog is records of an 8-byte big-endian µs timestamp followed by one MAVLink 1 (0xFE) or
MAVLink 2 (0xFD) packet. `scan` walks the record chain once (the only per-record Python
loop, a few integer reads each) and keeps every record's offset and header; `decode` then
unpacks all packets of one message type at once with a numpy structured dtype built from
pymavlink's own message definitions, after checking their CRCs in a vectorised CRC-16/MCRF4XX.

Robustness: a truncated last record (recorder killed mid-write) is ignored and reported;
bytes that do not start a plausible record are skipped until the chain resumes; packets
with a bad CRC are dropped and counted.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

_STAMP = struct.Struct(">Q")
# A plausible tlog time stamp: between 1970 and ~2100 in µs, or small (boot-relative logs).
_MAX_STAMP_US = 4_102_444_800 * 1_000_000


@dataclass
class TlogIndex:
    path: str
    data: bytes
    t_us: np.ndarray  # record time stamps
    start: np.ndarray  # offset of the magic byte
    magic: np.ndarray  # 0xFE or 0xFD
    length: np.ndarray  # payload length
    msgid: np.ndarray
    sysid: np.ndarray
    compid: np.ndarray
    truncated_bytes: int = 0  # size of an incomplete last record (0 if none)
    skipped_bytes: int = 0  # bytes skipped while resynchronising
    bad_crc: dict[int, int] = field(default_factory=dict)  # msgid -> packets dropped
    _decoded: dict = field(default_factory=dict, repr=False)  # (name, sysid) -> decode result
    _padded: np.ndarray | None = field(default=None, repr=False)

    def padded(self) -> np.ndarray:
        """The file as uint8 with a zero tail, so gathers past a short last packet stay in bounds."""
        if self._padded is None:
            self._padded = np.concatenate([np.frombuffer(self.data, np.uint8), np.zeros(900, np.uint8)])
        return self._padded

    def __len__(self) -> int:
        return int(self.t_us.size)

    def names(self) -> dict[int, str]:
        return {int(m): message_name(int(m)) for m in np.unique(self.msgid)}


def message_name(msgid: int) -> str:
    cls = mavlink.mavlink_map.get(msgid)
    return cls.msgname if cls else f"UNKNOWN_{msgid}"


def message_id(name: str) -> int:
    return getattr(mavlink, f"MAVLINK_MSG_ID_{name}")


def scan(path: str | Path) -> TlogIndex:
    """Index every record of a tlog (see module doc for what is tolerated).

    The loop only follows the chain of record lengths; everything else (stamps, ids) is
    gathered afterwards with numpy from the record offsets.
    """
    data = Path(path).read_bytes()
    n = len(data)
    starts: list[int] = []
    append = starts.append
    pos, skipped, truncated = 0, 0, 0
    while pos + 9 <= n:
        magic = data[pos + 8]
        if magic == 0xFD:  # stamp, magic, 9 header bytes, payload, 2 CRC, optional 13 signature
            end = pos + 20 + data[pos + 9] + (13 if data[pos + 10] & 1 else 0) if pos + 11 <= n else n + 1
        elif magic == 0xFE:  # stamp, magic, 5 header bytes, payload, 2 CRC
            end = pos + 16 + data[pos + 9]
        else:
            pos += 1
            skipped += 1
            continue
        if end > n:
            truncated = n - pos
            break
        # normally the next record starts where this one ends; if not, only believe this
        # one if its stamp is plausible (else it was a false sync inside garbage)
        if end + 9 <= n and data[end + 8] not in (0xFD, 0xFE) and _STAMP.unpack_from(data, pos)[0] > _MAX_STAMP_US:
            pos += 1
            skipped += 1
            continue
        append(pos)
        pos = end
    if pos < n and not truncated:
        truncated = n - pos
    buf = np.frombuffer(data, np.uint8)
    st = np.array(starts, np.int64)
    stamp = buf[st[:, None] + np.arange(8)].copy().view(">u8").reshape(-1).astype(np.uint64)
    magic = buf[st + 8]
    v2 = magic == 0xFD

    def at(off_v2: int, off_v1: int) -> np.ndarray:
        return np.where(v2, buf[np.minimum(st + off_v2, n - 1)], buf[st + off_v1])

    msgid = np.where(v2, at(15, 13).astype(np.int64) | at(16, 13).astype(np.int64) << 8 |
                     at(17, 13).astype(np.int64) << 16, at(15, 13).astype(np.int64))
    return TlogIndex(str(path), data, stamp, st + 8, magic, buf[st + 9].astype(np.int64), msgid,
                     at(13, 11), at(14, 12), truncated, skipped)


# ---------------------------------------------------------------- vectorised decoding

_CODES = {"Q": "<u8", "q": "<i8", "I": "<u4", "i": "<i4", "H": "<u2", "h": "<i2", "B": "u1",
          "b": "i1", "f": "<f4", "d": "<f8", "c": "S1"}


@lru_cache(maxsize=None)
def _dtype(msgid: int) -> np.dtype:
    cls = mavlink.mavlink_map[msgid]
    tokens = re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format.lstrip("<"))
    fields = []
    for name, (count, code) in zip(cls.ordered_fieldnames, tokens):
        k = int(count) if count else 1
        if code == "s":
            fields.append((name, f"S{k}"))
        elif k > 1:
            fields.append((name, _CODES[code], (k,)))
        else:
            fields.append((name, _CODES[code]))
    dt = np.dtype(fields)
    assert dt.itemsize == cls.unpacker.size, cls.msgname
    return dt


def crc_mcrf4xx(rows: np.ndarray, lengths: np.ndarray, extra: int) -> np.ndarray:
    """CRC-16/MCRF4XX of each row's first `lengths[i]` bytes followed by the crc_extra byte.

    Vectorised across rows: one pass per byte column, rows shorter than the column skip it.
    """
    crc = np.full(rows.shape[0], 0xFFFF, np.uint32)
    for j in range(int(lengths.max(initial=0)) + 1):
        live = lengths >= j
        if not live.any():
            break
        byte = np.where(lengths == j, extra, rows[:, j] if j < rows.shape[1] else 0).astype(np.uint32)
        tmp = byte ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        new = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
        crc = np.where(live, new, crc)
    return crc


class Decoded(NamedTuple):
    t_us: np.ndarray  # receive stamps
    sysid: np.ndarray
    compid: np.ndarray
    fields: np.ndarray  # structured array, pymavlink field names


def decode(index: TlogIndex, name: str, sysid: int | None = None, compid: int | None = None) -> Decoded:
    """Every CRC-valid packet of message `name` (optionally only from sysid / compid).

    fields is a structured array with pymavlink's field names (arrays such as q as (n, k)).
    Results are cached on the index (readers ask for some messages twice).
    """
    key = (name, sysid, compid)
    if key not in index._decoded:
        index._decoded[key] = _decode(index, name, sysid, compid)
    return index._decoded[key]


def _decode(index: TlogIndex, name: str, sysid: int | None, compid: int | None):
    msgid = message_id(name)
    cls = mavlink.mavlink_map[msgid]
    dt = _dtype(msgid)
    sel = index.msgid == msgid
    if sysid is not None:
        sel &= index.sysid == sysid
    if compid is not None:
        sel &= index.compid == compid
    rows_idx = np.flatnonzero(sel)
    if rows_idx.size == 0:
        return Decoded(np.zeros(0, np.uint64), np.zeros(0, np.uint8), np.zeros(0, np.uint8), np.zeros(0, dt))
    buf = index.padded()
    # every window of 300 bytes, as a view: taking rows copies only the bytes each packet needs
    windows = np.lib.stride_tricks.sliding_window_view(buf, 300)
    start, magic, length = index.start[rows_idx], index.magic[rows_idx], index.length[rows_idx]
    hdr = np.where(magic == 0xFD, 10, 6)  # magic + header bytes before the payload
    # CRC covers everything after the magic up to the payload end, then crc_extra
    covered = hdr - 1 + length
    width = int(covered.max())
    cols = np.arange(width)
    region = windows[start + 1, :width]
    region = region * (cols[None, :] < covered[:, None])
    crc = crc_mcrf4xx(region, covered, cls.crc_extra)
    crc_pos = start + hdr + length
    wire = buf[crc_pos].astype(np.uint32) | (buf[crc_pos + 1].astype(np.uint32) << 8)
    ok = crc == wire
    if not ok.all():
        index.bad_crc[msgid] = index.bad_crc.get(msgid, 0) + int((~ok).sum())
        rows_idx, start, hdr, length = rows_idx[ok], start[ok], hdr[ok], length[ok]
    # payload, zero-padded to the full struct (MAVLink 2 trims trailing zeros)
    pcols = np.arange(dt.itemsize)
    payload = windows[start + hdr, : dt.itemsize] * (pcols[None, :] < length[:, None])
    fields = np.ascontiguousarray(payload).view(dt).reshape(-1)
    return Decoded(index.t_us[rows_idx], index.sysid[rows_idx], index.compid[rows_idx], fields)
