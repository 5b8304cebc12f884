"""Minimal ArduPilot DataFlash (.bin) writer: FMT records, then messages.

Enough to produce logs that pymavlink's DFReader (and so MAVExplorer, mavlogdump) reads:
every record is 0xA3 0x95, a type byte and the little-endian packed fields; a FMT record
(type 128) defines each message's name, format characters and column names first. Used to
generate test logs with a known content; also a way to export flights for ArduPilot tools.
"""

from __future__ import annotations

import struct
from pathlib import Path

# DataFlash format character -> (struct code, multiplier the reader applies)
FORMAT = {"b": ("b", 1), "B": ("B", 1), "h": ("h", 1), "H": ("H", 1), "i": ("i", 1), "I": ("I", 1),
          "f": ("f", 1), "d": ("d", 1), "n": ("4s", 1), "N": ("16s", 1), "Z": ("64s", 1),
          "c": ("h", 100), "C": ("H", 100), "e": ("i", 100), "E": ("I", 100), "L": ("i", 10_000_000),
          "M": ("B", 1), "q": ("q", 1), "Q": ("Q", 1)}
HEAD = b"\xa3\x95"
FMT_TYPE = 128


class DataFlashWriter:
    def __init__(self, path: str | Path, overwrite: bool = False):
        self._f = open(path, "wb" if overwrite else "xb")
        self._types: dict[str, tuple[int, str, tuple[str, ...], struct.Struct]] = {}
        self._next = 129
        self._emit_fmt(FMT_TYPE, "FMT", "BBnNZ", ("Type", "Length", "Name", "Format", "Columns"))

    def _emit_fmt(self, type_id: int, name: str, fmt: str, columns: tuple[str, ...]) -> None:
        st = struct.Struct("<" + "".join(FORMAT[c][0] for c in fmt))
        self._types[name] = (type_id, fmt, columns, st)
        body = struct.pack("<BB4s16s64s", type_id, 3 + st.size, name.encode(), fmt.encode(),
                           ",".join(columns).encode())
        self._f.write(HEAD + bytes([FMT_TYPE]) + body)

    def define(self, name: str, fmt: str, columns: str) -> None:
        cols = tuple(columns.split(","))
        if len(cols) != len(fmt):
            raise ValueError(f"{name}: {len(fmt)} format characters but {len(cols)} columns")
        self._emit_fmt(self._next, name, fmt, cols)
        self._next += 1

    def write(self, name: str, **values) -> None:
        type_id, fmt, cols, st = self._types[name]
        out = []
        for c, col in zip(fmt, cols):
            v = values[col]
            code, mult = FORMAT[c]
            if code.endswith("s"):
                out.append(v.encode() if isinstance(v, str) else v)
            elif code in "fd":
                out.append(float(v))
            else:
                out.append(int(round(v * mult)))
        self._f.write(HEAD + bytes([type_id]) + st.pack(*out))

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> "DataFlashWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
