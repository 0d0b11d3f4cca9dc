"""Import (formats, units, hand-eye frame), cleaning (ROI, outliers, table, fixture,
part selection) and bad input; the real fixtured scan comes out as the shell alone."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

from ndi_studio.cli import main
from ndi_studio.errors import NdiError
from ndi_studio.samples.parts import make_part
from ndi_studio.samples.scanner import LABEL_PART, ScanParams, simulate_scan
from ndi_studio.config import parse_roi
from ndi_studio.scan.clean import clean_scan
from ndi_studio.scan.clean_params import CleanParams
from ndi_studio.scan.handeye_frame import SCHEMA, hand_eye_to_dict, read_hand_eye
from ndi_studio.scan.importer import MIN_POINTS, CalibrationWarning, load_scan, scan_from_arrays
from ndi_studio.scan.table import find_table, ransac_plane
from ndi_studio.surface.topology import triangle_normals

I4 = np.eye(4)


def _cloud(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    p = np.column_stack([rng.uniform(0, 100, n), rng.uniform(0, 50, n), rng.normal(20, 0.05, n)])
    nrm = np.tile([0.0, 0.0, 1.0], (n, 1))
    return p, nrm


def _write_pc(path: Path, p, nrm=None):
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
    if nrm is not None:
        pc.normals = o3d.utility.Vector3dVector(nrm)
    assert o3d.io.write_point_cloud(str(path), pc)


# --------------------------------------------------------------------------------------
# formats, units, frame


def test_point_cloud_formats_read_the_same_points(tmp_path):
    p, nrm = _cloud()
    _write_pc(tmp_path / "a.ply", p, nrm)
    _write_pc(tmp_path / "a.pcd", p)
    np.savetxt(tmp_path / "a.xyz", np.hstack([p, nrm]), fmt="%.6f")
    (tmp_path / "a.pts").write_text(f"{len(p)}\n" + "\n".join(" ".join(f"{x:.6f}" for x in row) for row in p) + "\n")
    for name in ("a.ply", "a.pcd", "a.xyz", "a.pts"):
        s = load_scan(tmp_path / name, units="mm", hand_eye=I4)
        assert not s.is_mesh and s.n_points == len(p), name
        assert np.allclose(s.points, p, atol=1e-5), name
    assert load_scan(tmp_path / "a.xyz", units="mm", hand_eye=I4).normals is not None
    assert load_scan(tmp_path / "a.pts", units="mm", hand_eye=I4).normals is None


def test_mesh_formats_and_stl_soup_is_welded(tmp_path):
    box = o3d.geometry.TriangleMesh.create_box(100, 50, 10)
    for ext in ("ply", "stl", "obj"):
        box.compute_triangle_normals()
        assert o3d.io.write_triangle_mesh(str(tmp_path / f"b.{ext}"), box)
        s = load_scan(tmp_path / f"b.{ext}", units="mm", hand_eye=I4)
        assert s.is_mesh and len(s.triangles) == 12
        assert s.n_points == 8, ext  # STL's triangle soup is welded back to 8 corners


def test_units_guessed_from_extent_and_said(tmp_path):
    p, _ = _cloud()
    _write_pc(tmp_path / "m.ply", p / 1000.0)  # 0.1 m across
    s = load_scan(tmp_path / "m.ply", hand_eye=I4)
    assert s.units_read == "m" and s.units_assumed
    assert np.allclose(s.points, p, atol=1e-3)
    assert any("metres" in n for n in s.notes)
    with pytest.raises(NdiError, match="--units m"):   # told mm: a 0.1 mm "part" is metres read as mm
        load_scan(tmp_path / "m.ply", units="mm", hand_eye=I4)
    s2 = load_scan(tmp_path / "m.ply", units="m", hand_eye=I4)   # told: no guessing
    assert not s2.units_assumed and np.allclose(s2.points, p, atol=1e-6)
    _write_pc(tmp_path / "mm.ply", p)
    s3 = load_scan(tmp_path / "mm.ply", hand_eye=I4)
    assert s3.units_read == "mm" and s3.units_assumed and any("mm" in n for n in s3.notes)


def test_hand_eye_transform_is_applied_in_mm(tmp_path, monkeypatch):
    p, nrm = _cloud()
    _write_pc(tmp_path / "c.ply", p, nrm)
    c, s_ = math.cos(math.radians(90)), math.sin(math.radians(90))
    T = np.array([[c, -s_, 0, 0.5], [s_, c, 0, -0.25], [0, 0, 1, 1.0], [0, 0, 0, 1]])  # translation in m
    (tmp_path / "he.json").write_text(json.dumps(hand_eye_to_dict(T, units="m")))
    Tmm = read_hand_eye(tmp_path / "he.json")
    assert np.allclose(Tmm[:3, 3], [500.0, -250.0, 1000.0])
    s = load_scan(tmp_path / "c.ply", units="mm", hand_eye=tmp_path / "he.json")
    want = p @ T[:3, :3].T + [500.0, -250.0, 1000.0]
    assert np.allclose(s.points, want, atol=1e-6)
    assert np.allclose(s.normals, nrm @ T[:3, :3].T, atol=1e-9)
    # the default calibration/hand_eye.json of the working folder is found
    monkeypatch.chdir(tmp_path)
    (tmp_path / "calibration").mkdir()
    (tmp_path / "calibration" / "hand_eye.json").write_text(json.dumps(hand_eye_to_dict(T, units="m")))
    s2 = load_scan(tmp_path / "c.ply", units="mm")
    assert s2.frame_source.endswith("hand_eye.json") and np.allclose(s2.points, want, atol=1e-6)


def test_no_calibration_warns_and_uses_identity(tmp_path, monkeypatch):
    p, _ = _cloud()
    _write_pc(tmp_path / "c.ply", p)
    monkeypatch.chdir(tmp_path)
    with pytest.warns(CalibrationWarning):
        s = load_scan("c.ply", units="mm")
    assert s.frame_source.startswith("identity") and np.allclose(s.points, p)


@pytest.mark.parametrize("doc, words", [
    ({"schema": "other", "T_base_camera": np.eye(4).tolist(), "units": "mm"}, "schema"),
    ({"schema": SCHEMA, "T_base_camera": np.eye(4).tolist(), "units": "inch"}, "units"),
    ({"schema": SCHEMA, "T_base_camera": np.eye(3).tolist(), "units": "mm"}, "4 x 4"),
    ({"schema": SCHEMA, "T_base_camera": (2 * np.eye(4)).tolist(), "units": "mm"}, "last row"),
    ({"schema": SCHEMA, "T_base_camera": np.diag([1.0, 1.0, -1.0, 1.0]).tolist(), "units": "mm"}, "rotation"),
])
def test_bad_hand_eye_files(tmp_path, doc, words):
    (tmp_path / "he.json").write_text(json.dumps(doc))
    with pytest.raises(NdiError, match=words):
        read_hand_eye(tmp_path / "he.json")


# --------------------------------------------------------------------------------------
# bad input


def test_bad_inputs_each_say_what_is_wrong_and_do_not_stop_the_next(tmp_path):
    good = tmp_path / "good.xyz"
    p, _ = _cloud()
    np.savetxt(good, p, fmt="%.5f")
    (tmp_path / "empty.ply").write_bytes(b"")
    (tmp_path / "junk.ply").write_bytes(b"\x00\x01garbage, not a ply file" * 20)
    (tmp_path / "trunc.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 10\n")
    (tmp_path / "scan.txt").write_text("1 2 3\n")
    nan = p.copy()
    nan[17, 1] = np.nan
    np.savetxt(tmp_path / "nan.xyz", nan, fmt="%.5f")
    np.savetxt(tmp_path / "few.xyz", p[:120], fmt="%.5f")
    (tmp_path / "nofaces.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in p[:50]))
    (tmp_path / "ragged.xyz").write_text("1 2 3\n4 5\n")
    cases = {
        "missing.ply": "does not exist",
        "empty.ply": "empty",
        "junk.ply": "not a PLY",
        "trunc.ply": "end_header",
        "scan.txt": "unsupported",
        "nan.xyz": "NaN",
        "few.xyz": f"at least {MIN_POINTS}",
        "nofaces.obj": "no faces",
        "ragged.xyz": "parse",
    }
    for name, words in cases.items():
        with pytest.raises(NdiError, match=words):
            load_scan(tmp_path / name, units="mm", hand_eye=I4)
        s = load_scan(good, units="mm", hand_eye=I4)  # the next file is unaffected
        assert s.n_points == len(p)


def test_roi_that_removes_everything_is_an_error(tmp_path):
    p, _ = _cloud()
    scan = scan_from_arrays(p)
    with pytest.raises(NdiError, match="removes the whole scan"):
        clean_scan(scan, CleanParams(), roi=(500, 500, 500, 600, 600, 600))
    for bad in ("1,2,3", "1,2,3,0,5,6", "a,b,c,d,e,f"):
        with pytest.raises(NdiError):
            parse_roi(bad)
    assert parse_roi("0,0,0,1,2,3") == (0.0, 0.0, 0.0, 1.0, 2.0, 3.0)


def test_cli_mesh_bad_file_exits_2_with_message(tmp_path, capsys):
    (tmp_path / "x.ply").write_bytes(b"")
    assert main(["mesh", str(tmp_path / "x.ply"), "--out", str(tmp_path / "o.ply")]) == 2
    assert "empty" in capsys.readouterr().err
    assert not (tmp_path / "o.ply").exists()


# --------------------------------------------------------------------------------------
# cleaning


def test_voxel_downsampling_to_a_target_spacing():
    rng = np.random.default_rng(2)
    g = np.stack(np.meshgrid(np.arange(240) * 0.25, np.arange(240) * 0.25), -1).reshape(-1, 2)
    pts = np.column_stack([g, 30.0 + 0.1 * g[:, 0]]) + rng.normal(0, 0.02, (len(g), 3))
    scan = scan_from_arrays(pts)
    cloud, rep = clean_scan(scan, CleanParams(target_spacing=0.75, remove_table=False))
    assert rep.voxel_size == 0.75 and rep.removed_by_voxel > 0.8 * len(pts)
    assert 0.65 < rep.spacing < 0.85
    p = np.asarray(cloud.points)
    assert len(p) == rep.kept_points
    res = lambda q: q[:, 2] - (30.0 + 0.1 * q[:, 0])  # noqa: E731
    assert np.abs(res(p)).max() < 0.1 and res(p).std() < 0.75 * res(pts).std()  # averages: on the plane, less noise
    c2, rep2 = clean_scan(scan, CleanParams(target_spacing=0.1, remove_table=False))  # coarser already
    assert rep2.voxel_size is None and len(c2.points) == len(pts) - rep2.removed_outliers


def test_ransac_plane_is_seeded_and_accurate():
    rng = np.random.default_rng(3)
    n = np.array([0.05, -0.02, 1.0])
    n /= np.linalg.norm(n)
    xy = rng.uniform(-200, 200, (20000, 2))
    z = (-7.0 - n[0] * xy[:, 0] - n[1] * xy[:, 1]) / n[2] + rng.normal(0, 0.2, len(xy))
    pts = np.vstack([np.column_stack([xy, z]), rng.uniform(-200, 200, (5000, 3))])
    a = ransac_plane(pts, 1.0, seed=5)
    b = ransac_plane(pts, 1.0, seed=5)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    nn, d = a
    if nn[2] < 0:
        nn, d = -nn, -d
    assert np.degrees(np.arccos(min(1.0, nn @ n))) < 0.1 and abs(d - 7.0) < 0.1


@pytest.mark.parametrize("name", ["plate", "nosecone"])
def test_table_and_fixture_removed_from_a_simulated_capture(name):
    """A flat plate is a plane too: the table must still be the plane found, not the part."""
    part = make_part(name)
    sim = simulate_scan(part, ScanParams(spacing=1.0, table=True, seed=1))
    scan = scan_from_arrays(sim.points, source=name)
    table = find_table(scan.points, CleanParams())
    assert table is not None
    n, off, tilt = table
    z_table = part.bounds()[0][2] - ScanParams().table_drop
    assert tilt < 0.5 and abs(-off / n[2] - z_table) < 0.5
    cloud, rep = clean_scan(scan)
    kept = np.asarray(cloud.points)
    # which simulated points were kept (exact coordinates)
    idx = {tuple(r) for r in np.round(kept, 9)}
    is_kept = np.array([tuple(r) in idx for r in np.round(sim.points, 9)])
    good_part = (sim.labels == LABEL_PART) & ~sim.outlier
    assert is_kept[good_part].mean() > 0.995
    assert (sim.labels[is_kept] == LABEL_PART).mean() > 0.999
    # wrong-depth outliers (4-40 mm along the ray) go; one that lands ~2 mm off a steep
    # flank may pass for a surface point (meshing's denoise pulls it back in)
    assert is_kept[sim.outlier].mean() <= 0.02
    assert rep.table_plane is not None and rep.removed_table > 0 and rep.removed_clusters >= 1
    assert "table" in rep.summary()


def test_part_selection_prefers_the_cluster_at_the_roi_centre():
    rng = np.random.default_rng(0)
    big = np.column_stack([rng.uniform(0, 200, 8000), rng.uniform(0, 200, 8000), rng.normal(50, 0.05, 8000)])
    small = np.column_stack([rng.uniform(400, 460, 3000), rng.uniform(0, 60, 3000), rng.normal(50, 0.05, 3000)])
    scan = scan_from_arrays(np.vstack([big, small]))
    params = CleanParams(remove_table=False)
    c1, r1 = clean_scan(scan, params)
    # (a handful of corner points of the random sampling go as outliers)
    def on_big(c):
        p = np.asarray(c.points)
        return len(p) > 7950 and p[:, 0].max() < 201

    assert on_big(c1) and "largest" in r1.selection
    c2, r2 = clean_scan(scan, params, roi=(300, -100, 0, 560, 160, 100))
    assert len(c2.points) > 2980 and np.asarray(c2.points)[:, 0].min() > 399
    c3, r3 = clean_scan(scan, params, roi=(-300, -300, 0, 1000, 400, 100))  # centre (350, 50): in neither box
    assert on_big(c3) and "largest" in r3.selection
    c4, r4 = clean_scan(scan, params, roi=(-200, -200, 0, 300, 300, 100))  # centre (50, 50) on the big one
    assert on_big(c4) and "ROI centre" in r4.selection


# --------------------------------------------------------------------------------------
# the real scan


@pytest.fixture(scope="module")
def dac(shared_data):
    scan = load_scan(shared_data / "real" / "dac_scan_with_fixture.ply", hand_eye=I4)
    mesh, rep = clean_scan(scan)
    return scan, mesh, rep


def test_real_scan_is_read_as_metres(dac):
    scan, _, _ = dac
    assert scan.is_mesh and scan.units_read == "m" and scan.units_assumed
    ext = np.ptp(scan.points, axis=0)
    assert np.allclose(ext, [758, 531, 222], atol=3)


def test_real_scan_comes_out_as_the_curved_shell_alone(dac):
    scan, mesh, rep = dac
    v = np.asarray(mesh.vertices)
    tri = np.asarray(mesh.triangles)
    # the table: the dominant plane under the part, nearly level, about 94 mm below the origin
    n = np.asarray(rep.table_plane[:3])
    assert rep.table_tilt_deg < 3.0 and rep.removed_table > 20000
    height = v @ n + rep.table_plane[3]
    assert height.min() > CleanParams().table_tolerance  # nothing of the table is left
    # the table plane is under everything that was kept, and the shell rises well above it
    assert np.percentile(height, 99) > 180
    # one connected shell; fixture posts, table remnants and veils are gone
    _, labels, _ = mesh.cluster_connected_triangles()
    assert len(np.unique(np.asarray(labels))) == 1
    assert rep.removed_clusters > 10 and rep.removed_steep > 5000
    slope = np.degrees(np.arccos(np.clip(np.abs(triangle_normals(v, tri)[:, 2]), 0, 1)))
    assert slope.max() <= 80.0 + 1e-6
    # its size: ~727 x 462 x 188 mm, ~0.26 m² (the raw capture is 758 x 531 x 222 mm, 0.47 m²)
    ext = np.ptp(v, axis=0)
    assert np.allclose(ext, [727, 462, 188], atol=15), ext
    assert 240e3 < rep.kept_area < 285e3
    assert 45000 < len(v) < 60000
    # it is the curved shell: across y the top is an arch, its crest > 50 mm above its edges
    mid = np.abs(v[:, 0] - 1650) < 10
    ys, zs = v[mid, 1], v[mid, 2]
    assert zs.max() > 115 and zs.max() - zs[np.argmin(ys)] > 50 and zs.max() - zs[np.argmax(ys)] > 50
    assert 40 < ys[np.argmax(zs)] < 100  # crest inside, not at an edge


def test_real_scan_roi_crop_keeps_the_shell(dac):
    scan, mesh, _ = dac
    roi = (1100, -250, -200, 2000, 350, 300)  # mm, around the part
    m2, rep = clean_scan(scan, CleanParams(), roi=roi)
    assert "ROI centre" in rep.selection
    assert len(m2.triangles) == len(mesh.triangles)
