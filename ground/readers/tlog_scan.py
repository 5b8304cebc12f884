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
    """Index every record of a tlog (see module doc for what is tolerated)."""
    data = Path(path).read_bytes()
    n = len(data)
    t_l, s_l, mg_l, ln_l, id_l, sy_l, co_l = [], [], [], [], [], [], []
    pos, skipped, truncated = 0, 0, 0
    unpack = _STAMP.unpack_from
    while pos + 9 <= n:
        magic = data[pos + 8]
        if magic == 0xFD:
            if pos + 20 > n:
                truncated = n - pos
                break
            ln = data[pos + 9]
            end = pos + 8 + 12 + ln + (13 if data[pos + 10] & 1 else 0)
            if end > n:
                truncated = n - pos
                break
            t = unpack(data, pos)[0]
            if t > _MAX_STAMP_US:
                pos += 1
                skipped += 1
                continue
            t_l.append(t); s_l.append(pos + 8); mg_l.append(0xFD); ln_l.append(ln)
            id_l.append(data[pos + 15] | data[pos + 16] << 8 | data[pos + 17] << 16)
            sy_l.append(data[pos + 13]); co_l.append(data[pos + 14])
            pos = end
        elif magic == 0xFE:
            if pos + 16 > n:
                truncated = n - pos
                break
            ln = data[pos + 9]
            end = pos + 8 + 8 + ln
            if end > n:
                truncated = n - pos
                break
            t = unpack(data, pos)[0]
            if t > _MAX_STAMP_US:
                pos += 1
                skipped += 1
                continue
            t_l.append(t); s_l.append(pos + 8); mg_l.append(0xFE); ln_l.append(ln)
            id_l.append(data[pos + 13]); sy_l.append(data[pos + 11]); co_l.append(data[pos + 12])
            pos = end
        else:
            pos += 1
            skipped += 1
    if pos < n and not truncated:
        truncated = n - pos
    return TlogIndex(str(path), data, np.array(t_l, np.uint64), np.array(s_l, np.int64),
                     np.array(mg_l, np.uint8), np.array(ln_l, np.int64), np.array(id_l, np.int64),
                     np.array(sy_l, np.uint8), np.array(co_l, np.uint8), truncated, skipped)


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


def decode(index: TlogIndex, name: str, sysid: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_us, sysid, fields) for every CRC-valid packet of message `name`.

    fields is a structured array with pymavlink's field names (arrays such as q as (n, k)).
    """
    msgid = message_id(name)
    cls = mavlink.mavlink_map[msgid]
    dt = _dtype(msgid)
    sel = index.msgid == msgid
    if sysid is not None:
        sel &= index.sysid == sysid
    rows_idx = np.flatnonzero(sel)
    if rows_idx.size == 0:
        return np.zeros(0, np.uint64), np.zeros(0, np.uint8), np.zeros(0, dt)
    buf = np.frombuffer(index.data, np.uint8)
    start, magic, length = index.start[rows_idx], index.magic[rows_idx], index.length[rows_idx]
    hdr = np.where(magic == 0xFD, 10, 6)  # magic + header bytes before the payload
    width = int((hdr - 1 + length).max()) + 1
    # CRC covers everything after the magic up to the payload end, then crc_extra
    cols = np.arange(width)
    gather = start[:, None] + 1 + cols[None, :]
    covered = hdr - 1 + length
    region = np.where(cols[None, :] < covered[:, None], buf[np.minimum(gather, buf.size - 1)], 0).astype(np.uint8)
    crc = crc_mcrf4xx(region, covered, cls.crc_extra)
    crc_pos = start + hdr + length
    wire = buf[crc_pos].astype(np.uint32) | (buf[crc_pos + 1].astype(np.uint32) << 8)
    ok = crc == wire
    if not ok.all():
        index.bad_crc[msgid] = index.bad_crc.get(msgid, 0) + int((~ok).sum())
    rows_idx, start, hdr, length = rows_idx[ok], start[ok], hdr[ok], length[ok]
    # payload, zero-padded to the full struct (MAVLink 2 trims trailing zeros)
    size = dt.itemsize
    pcols = np.arange(size)
    pgather = (start + hdr)[:, None] + pcols[None, :]
    payload = np.where(pcols[None, :] < length[:, None], buf[np.minimum(pgather, buf.size - 1)], 0).astype(np.uint8)
    fields = np.ascontiguousarray(payload).view(dt).reshape(-1)
    return index.t_us[rows_idx], index.sysid[rows_idx], fields
