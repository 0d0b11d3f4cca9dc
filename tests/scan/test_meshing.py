"""Meshing: ball pivoting on the simulated scans matches the true surfaces; repair
(holes, non-manifold pieces, orientation) on constructed defects; determinism."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest

from ndi_studio.cli import main
from ndi_studio.errors import NdiError
from ndi_studio.job.chain import scan_to_mesh
from ndi_studio.samples.parts import PART_NAMES, make_part
from ndi_studio.samples.scanner import ScanParams, simulate_scan
from ndi_studio.scan.importer import load_scan, scan_from_arrays
from ndi_studio.scan.mesh_params import MeshParams
from ndi_studio.scan.meshing import measure_spacing, mesh_points, mesh_quality
from ndi_studio.scan.repair import orient_up, repair_mesh
from ndi_studio.surface.topology import Topology, triangle_areas


def _true_distances(part, mesh, n=100_000, seed=0):
    """Distances (mm) from area-uniform samples of the true surface to ``mesh``."""
    v = part.vertices
    t = part.triangles
    a = triangle_areas(v, t)
    rng = np.random.default_rng(seed)
    ti = rng.choice(len(t), size=n, p=a / a.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    bary = np.column_stack([1 - s, s * (1 - r2), s * r2])
    uv = np.einsum("nk,nkd->nd", bary, part.uv[t[ti]])
    q = part.point_at(uv)  # exactly on the analytic surface
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    return scene.compute_distance(o3d.core.Tensor(q.astype(np.float32))).numpy()


@pytest.fixture(scope="module")
def meshed():
    """Every sample part, scanned with the default scanner (0.5 mm, 0.05 mm noise,
    0.1 % outliers), imported, cleaned and meshed."""
    out = {}
    for name in PART_NAMES:
        part = make_part(name)
        sim = simulate_scan(part, ScanParams())
        res = scan_to_mesh(scan_from_arrays(sim.points, source=name))
        out[name] = (part, sim, res)
    return out


@pytest.mark.parametrize("name", PART_NAMES)
def test_mesh_matches_the_true_surface(meshed, name):
    part, sim, res = meshed[name]
    rep = res.mesh_report
    assert abs(rep.area - part.area) / part.area < 0.02, (rep.area, part.area)
    d = _true_distances(part, res.mesh)
    assert np.quantile(d, 0.99) < 0.3, np.quantile(d, 0.99)
    # a clean surface: one piece, manifold, oriented up, the true count of boundary loops
    assert rep.components == 1 and rep.edge_manifold and rep.vertex_manifold and rep.oriented
    assert rep.boundary_loops == 1 + part.n_holes
    n = np.asarray(res.mesh.triangle_normals)
    assert (n[:, 2] > 0).mean() > 0.999
    # the quality report
    assert rep.points_used > 0.99 * res.clean.kept_points
    assert rep.spacing == pytest.approx(0.5, rel=0.2)
    assert rep.radii == pytest.approx([f * rep.spacing for f in MeshParams().radius_factors])
    assert res.clean.removed_outliers >= 0.97 * sim.outlier.sum()


def test_measured_spacing_grid_and_random():
    g = np.stack(np.meshgrid(np.arange(200) * 0.5, np.arange(200) * 0.5), -1).reshape(-1, 2)
    grid = np.column_stack([g, np.zeros(len(g))])
    assert measure_spacing(grid) == pytest.approx(0.5, rel=0.15)
    rng = np.random.default_rng(0)
    rnd = np.column_stack([rng.uniform(0, 100, 40000), rng.uniform(0, 100, 40000), np.zeros(40000)])
    assert measure_spacing(rnd) == pytest.approx(0.5, rel=0.1)  # 100² / 40000 = 0.25 mm² per point


def _plate_mesh():
    return make_part("plate").mesh


def test_small_holes_are_filled_a_real_hole_is_kept():
    m = _plate_mesh()
    v = np.asarray(m.vertices)
    t = np.asarray(m.triangles)
    c = v[t].mean(axis=1)
    near = np.linalg.norm(c[:, :2] - [350.0, 0.0], axis=1) < 1.2  # a ~2.5 mm noise hole
    holed = o3d.geometry.TriangleMesh(m.vertices, o3d.utility.Vector3iVector(t[~near]))
    assert mesh_quality(holed).boundary_loops == 2
    fixed, st = repair_mesh(holed, MeshParams(), spacing=1.0)
    q = mesh_quality(fixed)
    assert st.holes_filled == 1 and q.boundary_loops == 1 and q.oriented
    assert q.area == pytest.approx(make_part("plate").area, rel=1e-3)
    # plate_hole's 60 mm hole is a feature, never filled
    ph = make_part("plate_hole").mesh
    fixed2, st2 = repair_mesh(ph, MeshParams(), spacing=1.0)
    assert st2.holes_filled == 0 and mesh_quality(fixed2).boundary_loops == 2


def test_non_manifold_pieces_and_orientation_are_repaired():
    m = _plate_mesh()
    v = np.asarray(m.vertices).copy()
    t = np.asarray(m.triangles).copy()
    rng = np.random.default_rng(1)
    flip = rng.random(len(t)) < 0.3
    t[flip] = t[flip][:, [0, 2, 1]]  # scrambled orientation
    # a third triangle on an interior edge (non-manifold edge) and a bow-tie at a corner vertex
    e = t[1000, :2]
    extra_v = len(v)
    v = np.vstack([v, v[e].mean(axis=0) + [0, 0, 3.0], v[t[0, 0]] + [-2.0, -2.0, 0], v[t[0, 0]] + [-2.0, 0.5, 0]])
    t = np.vstack([t, [e[0], e[1], extra_v], [t[0, 0], extra_v + 1, extra_v + 2]])
    bad = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(t))
    topo = Topology(t, len(v))
    assert (topo.counts > 2).sum() == 1 and not np.all(topo.consistent_pairs())
    fixed, st = repair_mesh(bad, MeshParams(), spacing=1.0)
    q = mesh_quality(fixed)
    assert st.non_manifold_edges == 1 and st.non_manifold_vertices >= 1
    assert q.edge_manifold and q.vertex_manifold and q.oriented and q.components == 1 and q.boundary_loops == 1
    assert (np.asarray(fixed.triangle_normals)[:, 2] > 0).all()


def test_orientation_propagates_over_a_curved_part():
    m = make_part("nosecone").mesh
    v, t = np.asarray(m.vertices), np.asarray(m.triangles).copy()
    t[::3] = t[::3][:, [0, 2, 1]]
    t2, n_flipped = orient_up(v, t)
    assert n_flipped == len(t[::3])
    assert np.array_equal(t2, np.asarray(m.triangles))


def test_meshing_is_deterministic_and_needs_points():
    part = make_part("taper")
    sim = simulate_scan(part, ScanParams(spacing=1.5, seed=3))
    m1, r1 = mesh_points(sim.points)
    m2, r2 = mesh_points(sim.points.copy())
    assert np.array_equal(np.asarray(m1.triangles), np.asarray(m2.triangles))
    assert np.array_equal(np.asarray(m1.vertices), np.asarray(m2.vertices))
    assert r1.to_dict()["area"] == r2.to_dict()["area"]
    with pytest.raises(NdiError, match="at least"):
        mesh_points(sim.points[:100])


def test_mesh_input_is_cleaned_and_repaired_not_remeshed(tmp_path):
    part = make_part("airfoil")
    o3d.io.write_triangle_mesh(str(tmp_path / "a.stl"), part.mesh)  # STL: a triangle soup
    res = scan_to_mesh(tmp_path / "a.stl", units="mm", hand_eye=np.eye(4))
    assert res.mesh_report.triangles == len(part.triangles)
    assert res.mesh_report.area == pytest.approx(part.area, rel=1e-3)
    assert res.mesh_report.boundary_loops == 1 and res.mesh_report.oriented


def test_cli_mesh_writes_the_part_mesh(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no calibration/hand_eye.json here: identity, logged
    part = make_part("plate_hole")
    sim = simulate_scan(part, ScanParams(spacing=1.2, table=True, seed=2))
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sim.points / 1000.0))  # in metres
    o3d.io.write_point_cloud(str(tmp_path / "scan.pcd"), pc)
    out = tmp_path / "part.ply"
    assert main(["mesh", str(tmp_path / "scan.pcd"), "--out", str(out), "--units", "m",
                 "--report", str(tmp_path / "r.json")]) == 0
    text = capsys.readouterr().out
    assert "table plane" in text and "boundary loop" in text and str(out) in text
    m = load_scan(out, units="mm", hand_eye=np.eye(4))
    assert m.is_mesh
    lo, hi = part.bounds()
    assert np.allclose(m.points.min(axis=0)[:2], lo[:2], atol=3) and np.allclose(m.points.max(axis=0)[:2], hi[:2], atol=3)
    first = (tmp_path / "r.json").read_bytes()
    assert main(["mesh", str(tmp_path / "scan.pcd"), "--out", str(out), "--units", "m",
                 "--report", str(tmp_path / "r.json")]) == 0
    assert (tmp_path / "r.json").read_bytes() == first  # byte-identical reports


@pytest.mark.parametrize("name", PART_NAMES)
def test_scanned_meshes_segment_as_the_true_parts(meshed, name):
    from ndi_studio.segment.decomposition import decompose

    part, _, res = meshed[name]
    segs, rep = decompose(res.mesh)
    assert all(s.ok for s in segs), [s.reason for s in segs]
    assert sum(s.area for s in segs) == pytest.approx(res.mesh_report.area, rel=1e-6)
    if part.n_holes:
        assert len(segs) == 4  # around the hole: before, either side, after
    else:
        assert len(segs) == 1


def test_planes_in_threads_are_the_serial_planes(monkeypatch):
    """planes_from_neighbors in one chunk per core gives the rows one chunk gives."""
    import numpy as np
    from scipy.spatial import cKDTree

    import ndi_studio.scan.meshing as meshing

    rng = np.random.default_rng(5)
    pts = np.column_stack([rng.uniform(0, 50, 9000), rng.uniform(0, 30, 9000), np.zeros(9000)])
    pts[:, 2] = 0.3 * np.sin(pts[:, 0]) + rng.normal(0, 0.01, len(pts))
    _, idx = cKDTree(pts).query(pts, k=12)
    monkeypatch.setattr(meshing, "PARALLEL_ROWS", 10**9)
    c1, n1 = meshing.planes_from_neighbors(pts, idx)
    monkeypatch.setattr(meshing, "PARALLEL_ROWS", 1000)
    monkeypatch.setattr(meshing.os, "cpu_count", lambda: 3)
    c2, n2 = meshing.planes_from_neighbors(pts, idx)
    np.testing.assert_array_equal(c1, c2)
    np.testing.assert_array_equal(n1, n2)
