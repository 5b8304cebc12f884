"""Fast MAVLink 2 framing for the telemetry hot path: one precompiled layout per message.

pymavlink's generic path builds a message object, then a header object, then CRCs the frame
in Python for every packet (~15-25 us a message). Telemetry sends the same ~18 messages
hundreds of times a simulated second, so each gets a `Layout` compiled once from the
dialect's own metadata (field order, struct format, CRC extra, id): `pack` is one
`struct.pack`, the MAVLink 2 trailing-zero truncation (`bytes.rstrip`), a C CRC (fastcrc's
MCRF4XX, the X.25 CRC MAVLink specifies) and a bytes join. Unsigned frames only: a signing link keeps
using sitl.link.Packer. tests/test_sitl_wire.py holds every layout byte-identical to
pymavlink's encoder.

Layouts read pymavlink's generated classes (metadata only); sitl/link.py stays the module
that talks to pymavlink's parser and sockets.
"""

from __future__ import annotations

import struct
from operator import itemgetter
from typing import Any, Mapping, Sequence

from pymavlink.dialects.v20 import ardupilotmega as _dialect

try:  # pymavlink depends on fastcrc; fall back to its own CRC if a build lacks it
    from fastcrc.crc16 import mcrf4xx as _crc16
except ImportError:  # pragma: no cover - exercised only without fastcrc
    from pymavlink.generator.mavcrc import x25crc as _X25

    def _crc16(data: bytes) -> int:
        return _X25(data).crc

MAVLINK2_STX = 0xFD
_HEADER = struct.Struct("<BBBBBBBHB")  # stx, len, incompat, compat, seq, sys, comp, msgid lo16, msgid hi8
_CRC = struct.Struct("<H")


class Layout:
    """One message's wire layout: field order, struct, id and CRC extra."""

    __slots__ = ("name", "msg_id", "crc_extra", "fields", "_struct", "_arrays", "_chars", "_id_lo", "_id_hi",
                 "_getter", "_plan", "_extra")

    def __init__(self, name: str):
        cls = getattr(_dialect, f"MAVLink_{name.lower()}_message", None)
        if cls is None:
            raise KeyError(f"unknown MAVLink message {name!r}")
        self.name = name
        self.msg_id = int(cls.id)
        self.crc_extra = int(cls.crc_extra)
        self.fields: tuple[str, ...] = tuple(cls.ordered_fieldnames)
        self._struct = struct.Struct(cls.unpacker.format)
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))  # wire order
        types = dict(zip(cls.fieldnames, cls.fieldtypes))
        self._chars = frozenset(f for f in self.fields if types[f] == "char")
        self._arrays = {f: lengths[f] for f in self.fields if lengths[f] and f not in self._chars}
        self._id_lo, self._id_hi = self.msg_id & 0xFFFF, self.msg_id >> 16
        self._extra = bytes((self.crc_extra,))
        # every field given and none of them char[]: one C call picks them in wire order;
        # array fields (their index, length) are then spread in place
        self._getter = itemgetter(*self.fields) if len(self.fields) > 1 else (lambda d, f=self.fields[0]: (d[f],))
        self._plan = None if self._chars else tuple((i, self._arrays[f]) for i, f in enumerate(self.fields)
                                                    if f in self._arrays)

    def values(self, fields: Mapping[str, Any]) -> Sequence:
        """The struct's argument list from a field mapping (missing fields are 0)."""
        if self._plan is not None:
            try:
                got = self._getter(fields)
            except KeyError:
                got = None
            if got is not None:
                if not self._plan:
                    return got
                out = list(got)
                for i, n in reversed(self._plan):  # from the end: earlier indices stay valid
                    v = out[i]
                    if v and len(v) == n:
                        out[i:i + 1] = v
                    else:
                        seq = list(v)[:n] if v else []
                        out[i:i + 1] = seq + [0] * (n - len(seq))
                return out
        out: list = []
        for f in self.fields:
            v = fields.get(f, 0)
            if f in self._chars:
                out.append(v.encode("ascii", "replace") if isinstance(v, str) else bytes(v or b""))
            elif f in self._arrays:
                n = self._arrays[f]
                seq = list(v) if v else []
                out.extend(seq[:n] + [0] * (n - len(seq)))
            else:
                out.append(v)
        return out

    def fields_of(self, values: Sequence[Any]) -> dict[str, Any]:
        """The inverse of `values`: struct arguments in wire order -> field mapping (arrays as
        lists, char[] as str), as pymavlink's decoder names them."""
        out: dict[str, Any] = {}
        i = 0
        for f in self.fields:
            n = self._arrays.get(f)
            if n:
                out[f] = list(values[i:i + n])
                i += n
                continue
            v = values[i]
            if f in self._chars:
                v = (v if isinstance(v, bytes) else str(v).encode()).split(b"\0", 1)[0].decode("ascii", "replace")
            out[f] = v
            i += 1
        return out


class WirePacker:
    """Msg name + fields -> MAVLink 2 bytes from one (system, component), with its own
    sequence counter (the same counter semantics as pymavlink: one per sender)."""

    def __init__(self, system_id: int, component_id: int = 1):
        self.system_id = system_id
        self.component_id = component_id
        self.seq = 0
        self._layouts: dict[str, Layout] = {}

    def layout(self, name: str) -> Layout:
        lay = self._layouts.get(name)
        if lay is None:
            lay = self._layouts[name] = Layout(name)
        return lay

    def pack(self, name: str, fields: Mapping[str, Any]) -> bytes:
        return self.pack_values(name, self.layout(name).values(fields))

    def pack_values(self, name: str, values: Sequence[Any]) -> bytes:
        """Like pack, from the struct's argument list in wire order (the telemetry path: the
        frame built inline: ~0.55 us a message)."""
        lay = self._layouts.get(name) or self.layout(name)
        seq = self.seq
        p = lay._struct.pack(*values).rstrip(b"\0") or b"\0"
        body = _HEADER.pack(MAVLINK2_STX, len(p), 0, 0, seq, self.system_id, self.component_id,
                            lay._id_lo, lay._id_hi) + p
        self.seq = (seq + 1) & 0xFF
        return body + _CRC.pack(_crc16(body[1:] + lay._extra))
