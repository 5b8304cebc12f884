"""Delimited text tables (CSV / TSV / semicolon, optionally .gz) -> float columns.

Shared by the CSV flight reader and the motion-capture marker reader. Empty cells and
"nan" become NaN (occluded marker, signal not logged in that row); lines starting with '#'
before the header are comments.
"""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np


class TableError(ValueError):
    """A table cannot be parsed; the message names the file and the line."""


def open_text(path: str | Path) -> str:
    path = Path(path)
    raw = path.read_bytes()
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    return raw.decode("utf-8-sig", errors="replace")


def sniff_delimiter(header: str) -> str:
    counts = {d: header.count(d) for d in ("\t", ",", ";")}
    best = max(counts, key=counts.get)
    return best if counts[best] > 0 else ","


def read_header(path: str | Path) -> list[str]:
    """Column names of a table (reads only up to the header line)."""
    path = Path(path)
    with open(path, "rb") as fb:
        magic = fb.read(2)
    opener = gzip.open if magic == b"\x1f\x8b" else open
    with opener(path, "rt", encoding="utf-8-sig", errors="replace") as f:
        for line in f:
            if line.strip() and not line.lstrip().startswith("#"):
                return [h.strip().strip('"') for h in line.rstrip("\r\n").split(sniff_delimiter(line))]
    raise TableError(f"{path}: no header line")


def read_table(path: str | Path, columns: list[str] | None = None) -> tuple[list[str], dict[str, np.ndarray]]:
    """(header, {column: float array}) for the named columns (all when None).

    A column whose cells are not numbers raises TableError naming it; rows shorter than the
    header (a truncated last line) are dropped.
    """
    text = open_text(path)
    lines = text.splitlines()
    i = 0
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith("#")):
        i += 1
    if i == len(lines):
        raise TableError(f"{path}: no header line")
    delim = sniff_delimiter(lines[i])
    header = [h.strip().strip('"') for h in lines[i].split(delim)]
    rows = [ln.split(delim) for ln in lines[i + 1:] if ln.strip()]
    rows = [r for r in rows if len(r) >= len(header)]
    wanted = header if columns is None else columns
    missing = [c for c in wanted if c not in header]
    if missing:
        raise TableError(f"{path}: no column(s) {', '.join(missing)}; the header has {', '.join(header)}")
    out: dict[str, np.ndarray] = {}
    for name in wanted:
        j = header.index(name)
        cells = np.array([r[j].strip().strip('"') or "nan" for r in rows], dtype=object)
        try:
            out[name] = cells.astype(float) if cells.size else np.zeros(0)
        except ValueError:
            bad = next(c for c in cells if not _is_number(c))
            raise TableError(f"{path}: column {name!r} holds a non-number ({bad!r})") from None
    return header, out


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False
