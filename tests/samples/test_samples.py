"""Sample parts (true surfaces) and the simulated scanner: geometry, reach, statistics, CLI."""

from __future__ import annotations

import math

import numpy as np
import open3d as o3d
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ndi_studio.cli import main
from ndi_studio.errors import NdiError
from ndi_studio.samples.parts import PART_NAMES, make_part
from ndi_studio.samples.scanner import LABEL_FIXTURE, LABEL_PART, LABEL_TABLE, ScanParams, scan_part, simulate_scan

SHOULDER = np.array([0.0, 0.0, 290.0])
WRIST_OFFSET = 232.0  # TCP 160 mm from the flange + flange to wrist centre, along the normal


@pytest.fixture(scope="module")
def parts():
    return {name: make_part(name) for name in PART_NAMES}


def _edges(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def _distance_to_mesh(mesh: o3d.geometry.TriangleMesh, pts: np.ndarray) -> np.ndarray:
    scene = o3d.t.geometry.RaycastingScene()
    t = o3d.t.geometry.TriangleMesh()
    t.vertex.positions = o3d.core.Tensor(np.asarray(mesh.vertices, np.float32))
    t.triangle.indices = o3d.core.Tensor(np.asarray(mesh.triangles, np.int32))
    scene.add_triangles(t)
    return scene.compute_distance(o3d.core.Tensor(pts.astype(np.float32))).numpy()


def _naca4412_upper(xi):
    """Independent NACA 4412 (closed trailing edge) upper surface, unit chord."""
    m, p, t = 0.04, 0.4, 0.12
    yt = 5 * t * (0.2969 * np.sqrt(xi) - 0.126 * xi - 0.3516 * xi**2 + 0.2843 * xi**3 - 0.1036 * xi**4)
    yc = np.where(xi < p, m / p**2 * (2 * p * xi - xi**2), m / (1 - p) ** 2 * (1 - 2 * p + 2 * p * xi - xi**2))
    th = np.arctan(np.where(xi < p, 2 * m / p**2 * (p - xi), 2 * m / (1 - p) ** 2 * (p - xi)))
    return xi - yt * np.sin(th), yc + yt * np.cos(th)


def test_names_and_unknown_part():
    assert PART_NAMES == ("plate", "airfoil", "nosecone", "stiffener", "taper", "plate_hole")
    with pytest.raises(NdiError) as err:
        make_part("wing")
    assert "wing" in str(err.value) and all(n in str(err.value) for n in PART_NAMES)


@pytest.mark.parametrize("name", PART_NAMES)
def test_mesh_quality(parts, name):
    part = parts[name]
    v, f = part.vertices, part.triangles
    assert len(f) > 20000 and np.isfinite(v).all()
    edges, counts = _edges(f)
    assert counts.max() == 2  # edge-manifold
    length = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
    assert 0.95 < np.median(length) < 1.05
    assert length.max() < 2.5 and length.min() > 0.4
    p = v[f]
    angles = []
    for i in range(3):
        a, b = p[:, (i + 1) % 3] - p[:, i], p[:, (i + 2) % 3] - p[:, i]
        cos = (a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        angles.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    assert np.min(angles) > 20.0  # no slivers


@pytest.mark.parametrize("name", PART_NAMES)
def test_normals_point_up_and_match_the_analytic_surface(parts, name):
    part = parts[name]
    v, f = part.vertices, part.triangles
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert np.all(fn[:, 2] > 0)
    n = part.normal_at(part.uv)
    assert np.all(n[:, 2] > 0) and np.allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.allclose(part.vertex_normals(), n)
    assert np.allclose(part.point_at(part.uv), v, atol=1e-9)
    # analytic normal at each triangle centroid vs the triangle's own normal
    c_uv = part.uv[f].mean(axis=1)
    cos = (part.normal_at(c_uv) * fn / np.linalg.norm(fn, axis=1, keepdims=True)).sum(1)
    assert np.degrees(np.arccos(np.clip(cos.min(), -1, 1))) < 2.0


def _boundary_loops(f: np.ndarray) -> tuple[np.ndarray, int]:
    edges, counts = _edges(f)
    b = edges[counts == 1]
    verts = np.unique(b)
    deg = np.bincount(b.ravel())
    assert np.all(deg[verts] == 2)  # simple closed loops
    idx = np.searchsorted(verts, b)
    g = coo_matrix((np.ones(len(b)), (idx[:, 0], idx[:, 1])), shape=(len(verts), len(verts)))
    n_loops, _ = connected_components(g, directed=False)
    return verts, n_loops


@pytest.mark.parametrize("name", PART_NAMES)
def test_boundary_is_exact(parts, name):
    part = parts[name]
    expected = 2 if name == "plate_hole" else 1
    verts, n_loops = _boundary_loops(part.triangles)
    assert n_loops == expected == part.n_holes + 1 == len(part.boundary)
    bv = part.vertices[verts]
    assert part.boundary_distance(bv).max() < 1e-6
    interior = np.setdiff1d(np.arange(len(part.vertices)), verts)
    assert part.boundary_distance(part.vertices[interior[:: max(1, len(interior) // 3000)]]).min() > 0.3
    for k, loop in enumerate(part.boundary):
        step = np.linalg.norm(np.diff(np.vstack([loop, loop[:1]]), axis=0), axis=1)
        assert step.max() <= 0.2 + 1e-9 and step.min() > 0.05
        assert part.boundary_distance(loop).max() < 1e-6
        area_xy = 0.5 * np.sum(loop[:, 0] * np.roll(loop[:, 1], -1) - np.roll(loop[:, 0], -1) * loop[:, 1])
        assert (area_xy > 0) == (k == 0)  # outer counter-clockwise seen from above, holes clockwise
    d, _ = cKDTree(np.vstack(part.boundary)).query(bv)
    assert d.max() < 0.11  # the polylines run through the mesh boundary


@pytest.mark.parametrize("name", PART_NAMES)
def test_area_and_reach(parts, name):
    part = parts[name]
    assert abs(part.mesh.get_surface_area() - part.area) < 5e-3 * part.area
    lo, hi = part.bounds()
    assert lo[2] >= 0.0 and hi[2] <= 130.0
    w = part.vertices + WRIST_OFFSET * part.normal_at(part.uv)
    assert np.linalg.norm(w - SHOULDER, axis=1).max() <= 520.0
    assert np.hypot(w[:, 0], w[:, 1]).min() >= 200.0


def test_known_dimensions(parts):
    # areas known in closed form
    assert parts["plate"].area == pytest.approx(260 * 180 - (4 - math.pi) * 25**2, abs=1e-9)
    assert parts["plate_hole"].area == pytest.approx(250 * 170 - (4 - math.pi) * 10**2 - math.pi * 30**2, abs=1e-9)
    assert parts["taper"].area == pytest.approx(0.5 * (200 + 70) * 250, abs=1e-9)
    # plate_hole: hole rim points 30 mm from the hole centre
    hole = parts["plate_hole"].boundary[1]
    assert np.allclose(np.hypot(hole[:, 0] - 390.0, hole[:, 1] - 15.0), 30.0, atol=1e-9)
    # taper: 200 mm wide at one end, 70 mm at the other, 250 mm long along its plane
    v = parts["taper"].vertices
    near, far = v[v[:, 0] < v[:, 0].min() + 1e-6], v[v[:, 0] > v[:, 0].max() - 1e-6]
    assert np.ptp(near[:, 1]) == pytest.approx(200.0, abs=1e-6) and np.ptp(far[:, 1]) == pytest.approx(70.0, abs=1e-6)
    assert np.linalg.norm(far.mean(0) - near.mean(0)) == pytest.approx(250.0, abs=1e-6)
    # stiffener: 64 mm wide, ~2 probe widths
    assert np.ptp(parts["stiffener"].vertices[:, 0]) == pytest.approx(64.0, abs=1e-6)
    assert 370 < np.ptp(parts["stiffener"].vertices[:, 1]) < 390
    # nosecone: shell of revolution about a line parallel to x; wide at one end, narrow at
    # the other; normals within 60° of +z; near-degenerate PCA (lambda1 ≈ lambda2)
    nc = parts["nosecone"]
    v = nc.vertices
    r = np.hypot(v[:, 1], v[:, 2] - 20.0)
    ends = [r[v[:, 0] < v[:, 0].min() + 0.01], r[v[:, 0] > v[:, 0].max() - 0.01]]
    assert np.ptp(ends[0]) < 1e-6 and np.ptp(ends[1]) < 1e-6 and ends[0][0] > 2 * ends[1][0]
    assert nc.normal_at(nc.uv)[:, 2].min() > 0.5 - 1e-6
    lam = np.linalg.eigvalsh(np.cov((v - v.mean(0)).T))[::-1]
    assert lam[1] > 0.8 * lam[0] and lam[2] > 0.03 * lam[0]
    # airfoil: the root section is a NACA 4412 upper surface scaled to the 180 mm chord
    af = parts["airfoil"]
    v = af.vertices
    root = v[v[:, 0] < v[:, 0].min() + 1e-9]
    xi = np.linspace(0.02, 1.0, 20001)
    xu, yu = _naca4412_upper(xi)
    y_le = 35.0 - 90.0
    z_expected = np.interp((root[:, 1] - y_le) / 180.0, xu, yu) * 180.0 + 55.0
    assert np.abs(root[:, 2] - z_expected).max() < 1e-3


def test_build_is_deterministic(parts):
    again = make_part("plate_hole")
    ref = parts["plate_hole"]
    assert np.array_equal(again.vertices, ref.vertices) and np.array_equal(again.triangles, ref.triangles)


def test_scanner_determinism(parts):
    part = parts["stiffener"]
    a = np.asarray(scan_part(part, ScanParams(spacing=1.0, seed=3)).points)
    b = np.asarray(scan_part(part, ScanParams(spacing=1.0, seed=3)).points)
    c = np.asarray(scan_part(part, ScanParams(spacing=1.0, seed=4)).points)
    assert np.array_equal(a, b)
    assert a.shape == c.shape and not np.array_equal(a, c)


def test_scan_spacing_and_exactness_without_noise(parts):
    part = parts["plate"]
    scan = simulate_scan(part, ScanParams(spacing=0.5, noise=0.0, outlier_fraction=0.0))
    pts = scan.points
    assert np.all(scan.labels == LABEL_PART) and not scan.outlier.any()
    nn = cKDTree(pts).query(pts, k=2, workers=-1)[0][:, 1]
    assert np.median(nn) == pytest.approx(0.5, rel=0.01)
    assert len(pts) == pytest.approx(part.area / 0.25, rel=0.01)
    assert np.abs(pts[:, 2] - 40.0).max() < 1e-9  # on the analytic surface
    curved = simulate_scan(parts["nosecone"], ScanParams(spacing=1.0, noise=0.0, outlier_fraction=0.0))
    assert _distance_to_mesh(parts["nosecone"].mesh, curved.points).max() < 0.02  # mesh chord error only


@pytest.mark.parametrize("name,noise", [("plate", 0.05), ("nosecone", 0.1), ("airfoil", 0.05)])
def test_scan_noise_and_outliers(parts, name, noise):
    part = parts[name]
    scan = simulate_scan(part, ScanParams(spacing=0.7, noise=noise, outlier_fraction=0.001, seed=1))
    d = _distance_to_mesh(part.mesh, scan.points)
    n = len(d)
    assert scan.outlier.sum() == round(0.001 * n)
    assert np.array_equal(d > 1.0, scan.outlier)  # every outlier is well off the surface, no other point is
    assert np.median(d[~scan.outlier]) == pytest.approx(0.6745 * noise, rel=0.06)
    assert d[scan.outlier].max() < 40.0


def test_table_and_fixture(parts):
    part = parts["plate"]
    plain = simulate_scan(part, ScanParams(spacing=1.0))
    scan = simulate_scan(part, ScanParams(spacing=1.0, table=True))
    pts, lab, out = scan.points, scan.labels, scan.outlier
    assert (lab == LABEL_PART).sum() == len(plain.points)
    table = pts[(lab == LABEL_TABLE) & ~out]
    fixture = pts[(lab == LABEL_FIXTURE) & ~out]
    assert len(table) > len(plain.points) and len(fixture) > 100
    assert np.abs(table[:, 2] - (40.0 - 60.0)).max() < 0.5
    assert np.all(fixture[:, 2] < 40.0 - 2.0) and np.all(fixture[:, 2] > 40.0 - 61.0)
    # the table reaches ~90 mm beyond the part on every side
    assert table[:, 0].min() < 220 - 85 and table[:, 0].max() > 480 + 85
    assert table[:, 1].min() < -90 - 85 and table[:, 1].max() > 90 + 85
    # occlusion: nothing below the plate is seen through it
    below = pts[(lab != LABEL_PART) & ~out]
    under = (below[:, 0] > 221) & (below[:, 0] < 479) & (np.abs(below[:, 1]) < 89)
    assert not under.any()
    # the fixture shows beside the part (it sticks out across the plate)
    assert np.abs(fixture[:, 1]).min() > 89.0


def test_scan_params_are_validated():
    for kw in ({"spacing": 0.0}, {"noise": -1.0}, {"outlier_fraction": 0.9}, {"seed": -1}, {"spacing": float("nan")}):
        with pytest.raises(NdiError):
            ScanParams(**kw)
    with pytest.raises(NdiError, match="rays"):
        simulate_scan(make_part("stiffener"), ScanParams(spacing=0.01, max_rays=100_000))


def test_cli_writes_files(parts, tmp_path, capsys):
    out, truth = tmp_path / "scan.ply", tmp_path / "truth.ply"
    args = ["sample", "taper", "--out", str(out), "--truth", str(truth), "--spacing", "2", "--seed", "5"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "taper" in text and "33750.0" in text and str(out) in text
    pcd = o3d.io.read_point_cloud(str(out))
    expected = simulate_scan(parts["taper"], ScanParams(spacing=2.0, seed=5)).points
    assert np.array_equal(np.asarray(pcd.points), expected)
    mesh = o3d.io.read_triangle_mesh(str(truth))
    assert np.array_equal(np.asarray(mesh.triangles), parts["taper"].triangles)
    assert np.array_equal(np.asarray(mesh.vertices), parts["taper"].vertices)
    first = out.read_bytes()
    assert main(args) == 0 and out.read_bytes() == first  # byte-identical rerun
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scan.ply", "truth.ply"]  # no temporary files left


def test_cli_errors(tmp_path, capsys):
    out = tmp_path / "scan.ply"
    assert main(["sample", "wing", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unknown sample part 'wing'" in err and "plate_hole" in err
    assert main(["sample", "plate", "--out", str(tmp_path / "scan.txt")]) == 2
    assert main(["sample", "plate", "--out", str(out), "--noise", "-1"]) == 2
    assert not any(tmp_path.iterdir())
    with pytest.raises(SystemExit) as ex:
        main(["sample", "--help"])
    assert ex.value.code == 0 and "ndi-studio sample airfoil --out scan.ply" in capsys.readouterr().out
