"""Motion capture: SVD absolute orientation with the reflection fix, occlusion, files, frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ground.mocap import MarkerLayout, absolute_orientation, load_layout, solve_file, solve_poses
from models import frames
from models.schema import SchemaError

# five markers (thesis set-up) on a 0.7 m-span quad (UX-4001 Mini class): four near the arm
# tips at slightly different heights and radii (so the set has no symmetry), one on a mast.
LAYOUT_FRD = np.array([[0.35, 0.0, -0.02], [0.0, 0.35, -0.03], [-0.35, 0.0, -0.02], [0.0, -0.30, -0.04],
                       [0.10, 0.06, -0.15]])
# "1 mm noise" = 1 mm RMS 3-D marker error (the way mocap accuracy is quoted): σ = 1/√3 mm per
# axis. (At σ = 1 mm per axis the per-frame floor with 3 markers is ~1 mm position by itself.)
SD_AXIS_M = 1e-3 / math.sqrt(3.0)


def _random_rotations(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.array([frames.rot_from_quat(tuple(x)) for x in q])


def _angle_deg(Ra, Rb):
    c = (np.einsum("nij,nij->n", Ra, Rb) - 1.0) / 2.0  # trace(Ra Rbᵀ)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _observe(rng, R, T, layout, sd=SD_AXIS_M, occlude=(1, 2)):
    obs = np.einsum("nij,mj->nmi", R, layout) + T[:, None] + rng.normal(0, sd, (len(R), len(layout), 3))
    for i in range(len(R)):
        k = rng.integers(occlude[0], occlude[1] + 1)
        obs[i, rng.choice(len(layout), k, replace=False)] = np.nan
    return obs


def test_random_poses_noise_and_occlusion_within_limits():
    rng = np.random.default_rng(42)
    n = 600
    R = _random_rotations(rng, n)
    T = rng.uniform(-3, 3, (n, 3))
    obs = _observe(rng, R, T, LAYOUT_FRD)
    Re, Te, resid, n_vis, refl = absolute_orientation(LAYOUT_FRD, obs)
    assert set(np.unique(n_vis)) == {3, 4}
    att = _angle_deg(Re, R)
    pos = np.linalg.norm(Te - T, axis=1)
    assert np.sqrt(np.mean(att ** 2)) < 0.2 and np.sqrt(np.mean(pos ** 2)) < 1e-3
    # plain V Uᵀ was a reflection in many frames (3 markers are always coplanar); all were fixed
    assert refl.sum() > 20
    assert np.all(np.linalg.det(Re) > 0.999)
    assert att[refl].max() < 1.0  # without the fix these would not even be rotations
    # residual is the per-frame fit error: about the noise level, larger with more markers
    assert 0.0 < np.median(resid[n_vis == 4]) < 1e-3


def test_flat_layout_reflections_fixed():
    rng = np.random.default_rng(3)
    flat = LAYOUT_FRD.copy()
    flat[:, 2] = 0.0  # a flat marker set, common on quads
    R = _random_rotations(rng, 300)
    T = rng.uniform(-2, 2, (300, 3))
    Re, Te, _, _, refl = absolute_orientation(flat, _observe(rng, R, T, flat, occlude=(0, 2)))
    assert refl.mean() > 0.2
    att = _angle_deg(Re, R)
    assert att.mean() < 0.2 and att.max() < 3.0  # worst: 3 markers nearly on a line


def test_too_few_or_collinear_markers_give_no_pose():
    R = np.eye(3)[None].repeat(2, 0)
    obs = np.einsum("nij,mj->nmi", R, LAYOUT_FRD).copy()
    obs[0, :3] = np.nan  # only two visible
    line = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0]])
    Re, Te, resid, n_vis, _ = absolute_orientation(LAYOUT_FRD, obs)
    assert np.isnan(Te[0]).all() and np.isfinite(Te[1]).all() and n_vis[0] == 2
    _, Tl, _, _, _ = absolute_orientation(line, line[None])
    assert np.isnan(Tl).all()


def test_euler_eq37_matches_truth():
    rng = np.random.default_rng(8)
    e = np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-1.2, 1.2, 50), rng.uniform(-3, 3, 50)])
    R = frames.rot_from_euler_array(e)
    obs = np.einsum("nij,mj->nmi", R, LAYOUT_FRD)
    lay = MarkerLayout(("a", "b", "c", "d", "e"), LAYOUT_FRD, world="ned", track_factor=1.0)
    track = solve_poses(np.arange(50) * 0.01, obs, lay)
    np.testing.assert_allclose(track.euler_rad, e, atol=1e-9)


LAYOUT_YAML = """kind: mocap_layout
schema_version: 1
body_frame: flu
unit: mm
markers:
  front: [250, 0, 20]
  left: [0, 250, 30]
  back: [-250, 0, 20]
  right: [0, -220, 40]
  top: [80, -50, 120]
tracks:
  world: {world}
  unit: mm
  time_column: {tcol}
"""


def test_vicon_style_csv_z_up_reads_back_in_ned_frd(tmp_path):
    """A known pose in a z-up (NWU) world with an FLU layout comes out as the same NED/FRD attitude."""
    (tmp_path / "layout.yaml").write_text(LAYOUT_YAML.format(world="nwu", tcol="Time"))
    lay = load_layout(tmp_path / "layout.yaml")
    # truth in NED/FRD: roll 10° right, pitch 5° up, heading 60°, 1.5 m above the origin
    R_ned = np.array(frames.rot_from_euler(*np.radians([10.0, 5.0, 60.0])))
    T_ned = np.array([1.0, 2.0, -1.5])
    world_ned = (R_ned @ lay.body_frd_m.T).T + T_ned
    world_nwu = frames.world_vec_to_ned_array(world_ned, "nwu")  # (its own inverse)
    rows = ["Frame,Time," + ",".join(f"{n} X,{n} Y,{n} Z" for n in lay.names)]
    for k in range(5):
        cells = []
        for j, p in enumerate(world_nwu * 1000.0):
            cells += ["", "", ""] if (k == 2 and j in (0, 3)) else [f"{c:.4f}" for c in p]
        rows.append(f"{k},{0.01 * k}," + ",".join(cells))
    (tmp_path / "markers.csv").write_text("\n".join(rows) + "\n")
    track = solve_file(tmp_path / "markers.csv", tmp_path / "layout.yaml")
    np.testing.assert_allclose(track.t_s, 0.01 * np.arange(5))
    assert list(track.n_visible) == [5, 5, 3, 5, 5]
    np.testing.assert_allclose(np.degrees(track.euler_rad), np.tile([10.0, 5.0, 60.0], (5, 1)), atol=1e-4)
    np.testing.assert_allclose(track.pos_ned_m, np.tile(T_ned, (5, 1)), atol=1e-6)
    log = track.to_flightlog({"source": "markers.csv"})
    assert log.series["z_ned_m"].v[0] == pytest.approx(-1.5)


def test_qualisys_style_tsv_with_metadata_and_enu(tmp_path):
    (tmp_path / "layout.yaml").write_text(LAYOUT_YAML.format(world="enu", tcol="Time"))
    lay = load_layout(tmp_path / "layout.yaml")
    T_ned = np.array([0.5, -0.5, -1.0])
    world_enu = frames.enu_to_ned_array(lay.body_frd_m + T_ned)  # level, heading north
    lines = ["NO_OF_FRAMES\t3", "MARKER_NAMES\t" + "\t".join(lay.names),
             "Frame\tTime\t" + "\t".join(f"{n} X\t{n} Y\t{n} Z" for n in lay.names)]
    for k in range(3):
        lines.append(f"{k}\t{k / 100}\t" + "\t".join(f"{c:.3f}" for p in world_enu * 1000 for c in p))
    (tmp_path / "m.tsv").write_text("\n".join(lines) + "\n")
    track = solve_file(tmp_path / "m.tsv", tmp_path / "layout.yaml")
    np.testing.assert_allclose(track.pos_ned_m[0], T_ned, atol=1e-6)
    np.testing.assert_allclose(track.euler_rad[0], 0.0, atol=1e-6)


def test_layout_errors(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("kind: mocap_layout\nschema_version: 1\nunit: inch\nmarkers: {a: [0, 0, 0]}\n")
    with pytest.raises(SchemaError, match="unit"):
        load_layout(p)
    p.write_text("kind: mocap_layout\nschema_version: 1\nmarkers: {a: [0, 0, 0], b: [1, 0, 0]}\n")
    with pytest.raises(SchemaError, match="at least 3"):
        load_layout(p)


def test_vicon_nexus_trajectories_export(tmp_path):
    """Two-row header (Subject:marker over X/Y/Z), a units row, frame numbers and the rate line."""
    (tmp_path / "layout.yaml").write_text(LAYOUT_YAML.format(world="nwu", tcol="Frame"))
    lay = load_layout(tmp_path / "layout.yaml")
    T_ned = np.array([0.2, 0.1, -0.8])
    world_nwu = frames.world_vec_to_ned_array(lay.body_frd_m + T_ned, "nwu") * 1000
    names_row = ",," + ",".join(f"Quad:{n},," for n in lay.names)
    lines = ["Trajectories", "100", names_row, "Frame,Sub Frame," + ",".join("X,Y,Z" for _ in lay.names),
             ",," + ",".join("mm,mm,mm" for _ in lay.names)]
    for k in range(1, 4):
        cells = [f"{c:.3f}" for c in world_nwu.ravel()]
        if k == 2:
            cells[3:6] = ["", "", ""]  # 'left' occluded
        lines.append(f"{k},0," + ",".join(cells))
    (tmp_path / "vicon.csv").write_text("\n".join(lines) + "\n")
    track = solve_file(tmp_path / "vicon.csv", tmp_path / "layout.yaml")
    np.testing.assert_allclose(track.t_s, [0.01, 0.02, 0.03])
    assert list(track.n_visible) == [5, 4, 5]
    np.testing.assert_allclose(track.pos_ned_m, np.tile(T_ned, (3, 1)), atol=1e-6)


def test_shipped_example_layout_loads():
    from importlib import resources

    lay = load_layout(resources.files("ground").joinpath("data/mocap_layout_example.yaml"))
    assert lay.names == ("front", "left", "back", "right", "mast") and lay.world == "nwu"
    np.testing.assert_allclose(lay.body_frd_m[1], [0.0, -0.35, -0.03])  # FLU left, up -> FRD
