"""Motion capture: marker tracks + a rigid body layout -> pose per frame (thesis §V, DESIGN §4).

Absolute orientation by SVD (Arun et al.): with the markers seen in a frame (>= 3; occlusion
is normal), centre both sets, H = Σ m_ci d_ciᵀ = U Λ Vᵀ, R = V Uᵀ, T = d̄ − R m̄. The thesis
omits the reflection case: when det(V Uᵀ) < 0 (always possible with 3 markers, which are
coplanar, or a flat layout under noise), V's last column is negated, giving the proper
rotation closest in the least-squares sense (Umeyama). Each frame reports its fit residual
(RMS of ‖d_i − R m_i − T‖ over the visible markers) and how many markers it used.

Tracks: CSV/TSV with one header line ('m1 X' / 'm1_x' / 'm1:X' columns; Qualisys TSV
metadata lines before it are skipped) or Vicon Nexus trajectory exports (a 'Subject:marker'
row over an X/Y/Z row, a units row, frame numbers); empty or NaN cells = occluded.

Frames: the layout is converted to body FRD and the tracks to world NED (models.frames)
before fitting, so R is directly the FRD -> NED attitude; Euler angles by thesis eq. 37.

Layout file (kind mocap_layout):

    kind: mocap_layout
    schema_version: 1
    body_frame: flu            # frame of the marker coordinates: frd or flu
    unit: mm                   # of the marker coordinates
    markers: {m1: [250, 0, 20], m2: [0, -250, 20], ...}
    tracks:                    # how the marker CSV/TSV is written
      world: nwu               # ned, nwu or enu (z-up systems: nwu or enu)
      unit: mm
      time_column: Time        # optional; default: the first column
      time_unit: s             # s, ms, us; or frame_rate_hz when the column counts frames
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ground.flightlog import FlightLog
from ground.readers import common
from ground.readers.table import (columns_from_rows, is_number, open_text, read_header, read_table,
                                  sniff_delimiter, split_cells)
from models import frames
from models.schema import Fields, SchemaError, load_document

MIN_MARKERS = 3
# visible markers whose body-frame spread is flatter than this (2nd / 1st singular value)
# are treated as collinear: the rotation about their line is not observable
COLLINEAR_RATIO = 0.05


@dataclass(frozen=True)
class MarkerLayout:
    names: tuple[str, ...]
    body_frd_m: np.ndarray  # (m, 3) marker positions in the body frame, FRD
    world: str = "nwu"  # frame of the tracks
    track_factor: float = 1e-3  # track unit -> m
    time_column: str | None = None
    time_factor: float = 1.0
    frame_rate_hz: float | None = None
    source: str = "<layout>"


@dataclass(frozen=True)
class PoseTrack:
    t_s: np.ndarray
    pos_ned_m: np.ndarray  # (n, 3), NaN where no pose
    rot: np.ndarray  # (n, 3, 3) FRD -> NED
    euler_rad: np.ndarray  # (n, 3) roll, pitch, yaw (eq. 37)
    residual_m: np.ndarray  # (n,) RMS fit residual over the visible markers
    n_visible: np.ndarray  # (n,) markers used
    reflection_fixed: np.ndarray  # (n,) bool: plain V Uᵀ was a reflection

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.pos_ned_m[:, 0])

    def to_flightlog(self, meta: dict | None = None) -> FlightLog:
        ok = self.valid
        cols = {"x_ned_m": self.pos_ned_m[ok, 0], "y_ned_m": self.pos_ned_m[ok, 1], "z_ned_m": self.pos_ned_m[ok, 2],
                "roll_rad": self.euler_rad[ok, 0], "pitch_rad": self.euler_rad[ok, 1], "yaw_rad": self.euler_rad[ok, 2]}
        m = {"reader": "mocap", "frames": "world NED, body FRD", **(meta or {})}
        return FlightLog.from_columns(self.t_s[ok], cols, m)


def absolute_orientation(body_m: np.ndarray, world_m: np.ndarray, visible: np.ndarray | None = None):
    """Vectorised SVD fit over frames.

    body_m: (m, 3) layout; world_m: (n, m, 3) observed markers (NaN = occluded);
    visible: optional (n, m) mask (default: finite observations).
    Returns (R (n,3,3), T (n,3), residual_m (n,), n_visible (n,), reflection_fixed (n,)), with
    NaN pose where fewer than 3 markers are visible or those seen are collinear.
    """
    body = np.asarray(body_m, float)
    obs = np.asarray(world_m, float)
    if obs.ndim == 2:
        obs = obs[None]
    vis = np.all(np.isfinite(obs), axis=-1) if visible is None else np.asarray(visible, bool)
    w = vis.astype(float)  # (n, m)
    n_vis = vis.sum(axis=1)
    cnt = np.maximum(n_vis, 1)[:, None]
    d = np.where(vis[..., None], obs, 0.0)
    m_bar = (w @ body) / cnt  # (n, 3)
    d_bar = d.sum(axis=1) / cnt
    mc = (body[None] - m_bar[:, None]) * w[..., None]
    dc = (d - d_bar[:, None]) * w[..., None]
    H = np.einsum("nki,nkj->nij", mc, dc)  # Σ m_c d_cᵀ
    U, _, Vt = np.linalg.svd(H)
    V = np.swapaxes(Vt, -1, -2)
    R = V @ np.swapaxes(U, -1, -2)
    refl = np.linalg.det(R) < 0
    V[refl, :, 2] *= -1.0  # the reflection fix
    R = V @ np.swapaxes(U, -1, -2)
    T = d_bar - np.einsum("nij,nj->ni", R, m_bar)
    pred = np.einsum("nij,mj->nmi", R, body) + T[:, None]
    err2 = np.where(vis, np.sum((np.where(vis[..., None], obs, 0.0) - pred) ** 2, axis=-1), 0.0)
    resid = np.sqrt(err2.sum(axis=1) / cnt[:, 0])
    sv = np.linalg.svd(mc, compute_uv=False)  # spread of the visible body markers
    ok = (n_vis >= MIN_MARKERS) & (sv[:, 1] > COLLINEAR_RATIO * np.maximum(sv[:, 0], 1e-12))
    R[~ok], T[~ok], resid[~ok] = np.nan, np.nan, np.nan
    return R, T, resid, n_vis, refl & ok


def solve_poses(t_s: np.ndarray, world_m: np.ndarray, layout: MarkerLayout) -> PoseTrack:
    """Poses from (n, m, 3) marker tracks already in metres and in layout.world axes."""
    ned = frames.world_vec_to_ned_array(world_m, layout.world)
    R, T, resid, n_vis, refl = absolute_orientation(layout.body_frd_m, ned)
    euler = frames.euler_from_rot_array(R)
    return PoseTrack(np.asarray(t_s, float), T, R, euler, resid, n_vis, refl)


# ---------------------------------------------------------------- files


def load_layout(path: str | Path) -> MarkerLayout:
    doc = load_document(path, "mocap_layout")
    src = str(path)
    f = Fields(doc, src)
    f.get_str("kind"), f.get_int("schema_version", min=1, max=1)
    body = f.get_str("body_frame", "frd", choices=frames.BODY_FRAMES)
    unit = f.get_str("unit", "m")
    fac = _length_factor(f, "unit", unit)
    mk = f.get_mapping("markers")
    names = tuple(str(k) for k in doc["markers"])
    pts = np.array([mk.get_floats(n, 3) for n in names]) * fac
    mk.done()
    if len(names) < MIN_MARKERS:
        raise SchemaError(f"{src}: 'markers' needs at least {MIN_MARKERS} markers, got {len(names)}")
    tr = f.get_mapping("tracks", {})
    world = tr.get_str("world", "ned", choices=frames.WORLD_FRAMES)
    tunit = tr.get_str("unit", "m")
    tfac = _length_factor(tr, "unit", tunit)
    tcol = tr.get_str("time_column", "") or None
    rate = tr.get_float("frame_rate_hz", 0.0, min=0.0) or None
    time_unit = tr.get_str("time_unit", "s", choices=("s", "ms", "us"))
    tr.done()
    f.done()
    return MarkerLayout(names, frames.body_vec_to_frd_array(pts, body), world, tfac, tcol,
                        common.UNITS[time_unit][1], rate, src)


def _length_factor(f: Fields, key: str, unit: str) -> float:
    if unit not in ("m", "cm", "mm"):
        raise f.error(key, f"must be m, cm or mm, got {unit!r}")
    return common.UNITS[unit][1]


_AXIS = re.compile(r"^(?P<name>.+?)[\s_:.\-]*(?P<axis>[XYZxyz])$")


def marker_columns(header: list[str], names: tuple[str, ...]) -> dict[str, tuple[str, str, str]]:
    """Marker -> its (x, y, z) column names, for 'm1 X', 'm1_x', 'm1:X', 'm1.x' ... styles."""
    found: dict[str, dict[str, str]] = {}
    for col in header:
        m = _AXIS.match(col.strip())
        if m:
            found.setdefault(m.group("name").strip(), {})[m.group("axis").lower()] = col
    out = {}
    for n in names:
        axes = found.get(n, {})
        if all(a in axes for a in "xyz"):
            out[n] = (axes["x"], axes["y"], axes["z"])
    return out


def _vicon_header(lines: list[str], names: tuple[str, ...]) -> tuple[list[str], int, float | None] | None:
    """Vicon Nexus 'Trajectories' CSV: a row of 'Subject:marker' names over a row of X, Y, Z.

    Returns (header as 'marker X' columns, index of the first data line, frame rate) or None.
    """
    rate = None
    if len(lines) > 1 and lines[0].strip().lower().startswith("trajectories"):
        try:
            rate = float(split_cells(lines[1])[0])
        except (ValueError, IndexError):
            rate = None
    for i in range(1, min(len(lines), 40)):
        axes = split_cells(lines[i])
        if sum(a.upper() in ("X", "Y", "Z") for a in axes) < 3 * MIN_MARKERS:
            continue
        top = split_cells(lines[i - 1]) + [""] * len(axes)
        header, current = [], ""
        for j, a in enumerate(axes):
            if top[j]:
                current = top[j].split(":")[-1].strip()  # drop the Vicon subject prefix
            header.append(f"{current} {a}" if a.upper() in ("X", "Y", "Z") else a)
        start = i + 1
        if start < len(lines) and not any(is_number(c) for c in split_cells(lines[start])[:1]):
            start += 1  # a units row (mm, mm, mm)
        if len(marker_columns(header, names)) >= MIN_MARKERS:
            return header, start, rate
    return None


def read_tracks(path: str | Path, layout: MarkerLayout) -> tuple[np.ndarray, np.ndarray]:
    """(t_s (n,), markers (n, m, 3) in metres, layout.world axes; NaN where occluded).

    Reads one-header-line CSV/TSV ('m1 X', 'm1_x', ... columns; Qualisys TSV metadata lines
    before it are skipped) and Vicon Nexus trajectory exports (names row over X/Y/Z row).
    """

    def is_header(cells: list[str]) -> bool:
        return len(marker_columns(cells, layout.names)) >= MIN_MARKERS

    lines = open_text(path).splitlines()
    vicon = _vicon_header(lines, layout.names)
    rate = layout.frame_rate_hz
    if vicon is not None:
        header, start, file_rate = vicon
        rate = rate or file_rate
        if not rate:
            raise SchemaError(f"{path}: Vicon trajectories count frames; set tracks.frame_rate_hz in the layout")
    else:
        header = read_header(path, is_header)
    cols = marker_columns(header, layout.names)
    missing = [n for n in layout.names if n not in cols]
    if len(cols) < MIN_MARKERS:
        raise SchemaError(f"{path}: markers {', '.join(missing)} of {layout.source} have no x/y/z columns "
                          f"(header: {', '.join(header[:12])}...)")
    tcol = layout.time_column or header[0]
    if tcol not in header:
        raise SchemaError(f"{path}: no time column {tcol!r}")
    wanted = [tcol] + [c for n in cols for c in cols[n]]
    if vicon is not None:
        data = columns_from_rows(path, lines[start:], header, sniff_delimiter(lines[start - 1]), wanted)
    else:
        _, data = read_table(path, columns=wanted, is_header=is_header)
    t = data[tcol] / rate if rate else data[tcol] * layout.time_factor
    xyz = np.full((t.size, len(layout.names), 3), np.nan)
    for j, n in enumerate(layout.names):
        if n in cols:
            xyz[:, j] = np.stack([data[c] for c in cols[n]], axis=-1) * layout.track_factor
    return t, xyz


def solve_file(tracks: str | Path, layout: MarkerLayout | str | Path) -> PoseTrack:
    lay = layout if isinstance(layout, MarkerLayout) else load_layout(layout)
    t, xyz = read_tracks(tracks, lay)
    return solve_poses(t, xyz, lay)
