"""Seeded random sample parts: determinism, geometry, reach, scan artefacts, CLI."""

from __future__ import annotations

import json

import numpy as np
import open3d as o3d
import pytest
from scipy.spatial import cKDTree

from ndi_studio.cli import main
from ndi_studio.errors import NdiError
from ndi_studio.samples.parts import ParamSurface, make_part
from ndi_studio.samples.random_outlines import OUTLINE_KINDS, gauss_area
from ndi_studio.samples.random_parts import random_part, reach_ok
from ndi_studio.samples.random_surfaces import MAX_SLOPE_DEG, SURFACE_KINDS
from ndi_studio.samples.scanner import LABEL_PART, ScanParams, simulate_scan

SEEDS = (0, 5, 9, 11, 34)  # strip/dome, scallops + 3 holes/cylinder, notch + 3 holes/dome, 3-gon/bumps, redrawn


@pytest.fixture(scope="module")
def samples():
    return {seed: random_part(seed) for seed in SEEDS}


def _edges(tri):
    e = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def test_deterministic(samples):
    a, b = samples[11], random_part(11)
    assert np.array_equal(a.part.vertices, b.part.vertices) and np.array_equal(a.part.triangles, b.part.triangles)
    assert a.spec == b.spec and a.scan == b.scan and a.part.name == "random_11"
    sa, sb = simulate_scan(a.part, a.scan), simulate_scan(b.part, b.scan)
    assert np.array_equal(sa.points, sb.points) and np.array_equal(sa.labels, sb.labels)
    assert not np.array_equal(samples[0].part.vertices[:100], a.part.vertices[:100])


@pytest.mark.parametrize("seed", SEEDS)
def test_geometry(samples, seed):
    s = samples[seed]
    p, spec = s.part, s.spec
    v, f = p.vertices, p.triangles
    assert spec["seed"] == seed and spec["name"] == f"random_{seed}"
    assert spec["outline"]["kind"] in OUTLINE_KINDS and spec["surface"]["kind"] in SURFACE_KINDS
    json.dumps(spec)  # plain data
    # faces up, slopes at most 70°, normals match the triangles
    n = p.normal_at(p.uv)
    assert n[:, 2].min() >= np.cos(np.radians(MAX_SLOPE_DEG)) - 1e-9
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert np.all(fn[:, 2] > 0)
    # ~1 mm triangles (close to an isometry)
    edges, counts = _edges(f)
    assert counts.max() == 2
    length = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
    assert 0.95 < np.median(length) < 1.05 and length.max() < 2.5
    t = v[f]
    for i in range(3):  # no slivers (tiny fillets are left sharp corners)
        a, b = t[:, (i + 1) % 3] - t[:, i], t[:, (i + 2) % 3] - t[:, i]
        cos = (a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).min() > 18.0
    # exact area, within 0.5 % of the mesh area
    assert abs(p.mesh.get_surface_area() - p.area) < 5e-3 * p.area
    # reach: every truth vertex, and lying above a table
    assert reach_ok(v, n).all()
    assert v[:, 2].min() >= -1e-6
    # boundary vertices on the analytic boundary; holes as drawn
    b = np.unique(edges[counts == 1])
    assert p.boundary_distance(v[b[:: max(1, len(b) // 500)]]).max() < 1e-6
    assert p.n_holes == spec["outline"]["n_holes"] == len(spec["outline"]["holes"]) == len(p.boundary) - 1


def test_gauss_area_against_closed_forms():
    plate = make_part("plate_hole")
    assert gauss_area(plate.loops, plate.surface) == pytest.approx(plate.area, rel=1e-9)
    taper = make_part("taper")
    assert gauss_area(taper.loops, taper.surface) == pytest.approx(taper.area, rel=1e-9)
    # cylinder of radius 100 over a 50 x 80 rectangle (arc-length parameters): area 4000
    cyl = ParamSurface(lambda uv: np.column_stack([uv[:, 0], 100 * np.sin(uv[:, 1] / 100),
                                                   100 * np.cos(uv[:, 1] / 100)]))
    loops = plate.loops[:1]
    assert gauss_area(loops, cyl) == pytest.approx(gauss_area(loops, plate.surface), rel=1e-9)


def test_redrawn_seed_records_why(samples):
    s = samples[34]
    assert s.attempt >= 1 and len(s.spec["rejected"]) == s.attempt and s.spec["attempt"] == s.attempt


def test_dropout_leaves_a_hole_in_the_part_points(samples):
    # a seed with a dropout on the part
    s = next(x for x in samples.values() if any(d["on_part"] and d["diameter"] > 4 for d in x.spec["scan"]["dropouts"]))
    d = next(d for d in s.spec["scan"]["dropouts"] if d["on_part"] and d["diameter"] > 4)
    scan = simulate_scan(s.part, s.scan)
    part_pts = scan.points[(scan.labels == LABEL_PART) & ~scan.outlier]
    r = np.hypot(part_pts[:, 0] - d["x"], part_pts[:, 1] - d["y"])
    inner = 0.5 * d["diameter"] - 0.5  # noise moves points by a few tenths at most
    assert not np.any(r < inner)
    assert np.any(r < 0.5 * d["diameter"] + 3.0 * s.scan.spacing)  # the part is there, around the spot
    # without the dropouts the spot is scanned
    plain = simulate_scan(s.part, ScanParams(**{**s.scan.__dict__, "dropouts": ()}))
    pp = plain.points[plain.labels == LABEL_PART]
    assert np.any(np.hypot(pp[:, 0] - d["x"], pp[:, 1] - d["y"]) < inner)


def test_steep_band_and_labels_consistent():
    part = make_part("nosecone")
    base = ScanParams(spacing=1.0, outlier_fraction=0.01, seed=2)
    full = simulate_scan(part, base)
    gone = simulate_scan(part, ScanParams(spacing=1.0, outlier_fraction=0.01, seed=2, steep_angle=45.0, steep_keep=0.0))
    thin = simulate_scan(part, ScanParams(spacing=1.0, outlier_fraction=0.01, seed=2, steep_angle=45.0, steep_keep=0.3))
    assert len(gone.points) < len(thin.points) < len(full.points)
    for s in (gone, thin):
        assert len(s.points) == len(s.labels) == len(s.outlier)
        assert s.outlier.sum() == round(0.01 * len(s.points))
    # no steep points left where the band is missing: the surface normal of the nearest truth vertex
    tree = cKDTree(part.vertices)
    clean = gone.points[~gone.outlier]
    _, j = tree.query(clean)
    assert part.normal_at(part.uv[j])[:, 2].min() > np.cos(np.radians(45.0)) - 0.02
    with pytest.raises(NdiError):
        ScanParams(steep_keep=1.5)
    with pytest.raises(NdiError):
        ScanParams(dropouts=((0.0, 0.0, -1.0),))


def test_bad_seeds():
    for bad in (-1, 1.5, True):
        with pytest.raises(NdiError):
            random_part(bad)


def test_cli(samples, tmp_path, capsys):
    out, truth, spec = tmp_path / "scan.ply", tmp_path / "truth.ply", tmp_path / "spec.json"
    args = ["sample", "random", "--seed", "11", "--out", str(out), "--truth", str(truth), "--spec", str(spec)]
    assert main(args) == 0
    text = capsys.readouterr().out
    s = samples[11]
    assert "random_11" in text and "outline" in text and s.spec["outline"]["kind"] in text
    assert json.loads(spec.read_text()) == json.loads(json.dumps(s.spec))
    pcd = o3d.io.read_point_cloud(str(out))
    assert np.array_equal(np.asarray(pcd.points), simulate_scan(s.part, s.scan).points)
    mesh = o3d.io.read_triangle_mesh(str(truth))
    assert np.array_equal(np.asarray(mesh.vertices), s.part.vertices)
    # explicit scan options override the drawn ones, the others stay as drawn
    assert main(args[:-2] + ["--spacing", "1.5", "--no-table"]) == 0
    capsys.readouterr()
    want = ScanParams(**{**s.scan.__dict__, "spacing": 1.5, "table": False})
    assert np.array_equal(np.asarray(o3d.io.read_point_cloud(str(out)).points), simulate_scan(s.part, want).points)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["scan.ply", "spec.json", "truth.ply"]
    # bad seeds: exit 2, nothing written
    bad = tmp_path / "bad"
    bad.mkdir()
    assert main(["sample", "random", "--seed", "-3", "--out", str(bad / "s.ply")]) == 2
    assert "seed" in capsys.readouterr().err and not any(bad.iterdir())
