"""Delimited text tables (CSV / TSV / semicolon, optionally .gz) -> float columns.

Shared by the CSV flight reader and the motion-capture marker reader. Empty cells and
"nan" become NaN (occluded marker, signal not logged in that row); lines starting with '#'
before the header are comments.
"""

from __future__ import annotations

import gzip
from pathlib import Path
from typing import Callable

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


def read_header(path: str | Path, is_header: Callable[[list[str]], bool] | None = None) -> list[str]:
    """Column names of a table (reads only up to the header line; see read_table)."""
    path = Path(path)
    with open(path, "rb") as fb:
        magic = fb.read(2)
    opener = gzip.open if magic == b"\x1f\x8b" else open
    with opener(path, "rt", encoding="utf-8-sig", errors="replace") as f:
        for line in f:
            line = line.rstrip("\r\n")
            if line.strip() and not line.lstrip().startswith("#") and (is_header is None or is_header(split_cells(line))):
                return split_cells(line)
    raise TableError(f"{path}: no header line")


def read_table(path: str | Path, columns: list[str] | None = None,
               is_header: Callable[[list[str]], bool] | None = None,
               text_columns: tuple[str, ...] = ()) -> tuple[list[str], dict[str, np.ndarray]]:
    """(header, {column: float array}) for the named columns (all when None).

    The header is the first line that is not blank or a '#' comment, or, with `is_header`,
    the first line whose cells it accepts (exports such as Qualisys TSV put metadata lines
    first). A column whose cells are not numbers raises TableError naming it; rows shorter
    than the header (a truncated last line) are dropped. `text_columns` come back as strings.
    """
    text = open_text(path)
    lines = text.splitlines()
    i = 0
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith("#") or
                              (is_header is not None and not is_header(split_cells(lines[i])))):
        i += 1
    if i == len(lines):
        raise TableError(f"{path}: no header line")
    return split_cells(lines[i]), columns_from_rows(path, lines[i + 1:], split_cells(lines[i]), sniff_delimiter(lines[i]),
                                               columns, text_columns)


def columns_from_rows(path: str | Path, lines: list[str], header: list[str], delim: str,
                      columns: list[str] | None = None, text_columns: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Parse data lines under a known header (for formats whose header spans several lines)."""
    rows = [ln.split(delim) for ln in lines if ln.strip()]
    rows = [r for r in rows if len(r) >= len(header)]
    wanted = header if columns is None else columns
    missing = [c for c in wanted if c not in header]
    if missing:
        raise TableError(f"{path}: no column(s) {', '.join(missing)}; the header has {', '.join(header)}")
    out: dict[str, np.ndarray] = {}
    for name in wanted:
        j = header.index(name)
        if name in text_columns:
            out[name] = np.array([r[j].strip().strip('"') for r in rows], dtype=object)
            continue
        cells = np.array([r[j].strip().strip('"') or "nan" for r in rows], dtype=object)
        try:
            out[name] = cells.astype(float) if cells.size else np.zeros(0)
        except ValueError:
            bad = next(c for c in cells if not is_number(c))
            raise TableError(f"{path}: column {name!r} holds a non-number ({bad!r})") from None
    return out


def split_cells(line: str) -> list[str]:
    return [h.strip().strip('"') for h in line.split(sniff_delimiter(line))]


def is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False
