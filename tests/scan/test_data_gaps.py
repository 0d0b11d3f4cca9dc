"""Data gaps are not holes; a sheet never ends in "no segment passes"; ``mesh`` +
``segment`` give the segments ``plan`` gets; no sliver is planned alone."""

from __future__ import annotations

import json
import math

import numpy as np
import open3d as o3d
import pytest
from scipy.spatial import Delaunay

from ndi_studio.cli import main
from ndi_studio.job.chain import chain_params, scan_to_segments
from ndi_studio.samples.parts import make_part
from ndi_studio.samples.scanner import ScanParams, simulate_scan
from ndi_studio.scan.importer import scan_from_arrays
from ndi_studio.scan.mesh_params import MeshParams
from ndi_studio.scan.meshing import mesh_quality
from ndi_studio.scan.repair import repair_mesh
from ndi_studio.segment.decomposition import SegmentParams, SegmentReport, _absorb_slivers, _segment_from, decompose

SPACING = 1.0  # coarse scan: fast


@pytest.fixture(scope="module")
def plate_scan():
    part = make_part("plate")  # 260 x 180 mm, centre (350, 0), top at z = 40
    sim = simulate_scan(part, ScanParams(spacing=SPACING, seed=1))
    return part, sim.points


def _cut(points, cuts):
    keep = np.ones(len(points), dtype=bool)
    for (x, y), r in cuts:
        keep &= np.hypot(points[:, 0] - x, points[:, 1] - y) > r
    return points[keep]


# the plate's outline runs x 220..480, y -90..90: the third gap is 16 mm from its edge
GAPS = [((290.0, 20.0), 3.0), ((400.0, -30.0), 4.0), ((236.0, 10.0), 3.0)]
#: holes 3 spacings across: the scanner measured all round them, so they are the
#: meshing's pinholes (filled and counted), not data gaps (MeshParams.gap_empty_factor)
PINHOLES = [((330.0, -50.0), 1.5), ((430.0, 40.0), 1.5)]


def test_small_gaps_are_filled_and_reported_a_big_hole_is_a_hole(plate_scan):
    part, pts = plate_scan
    clean, mesh, seg = chain_params()
    res = scan_to_segments(scan_from_arrays(_cut(pts, GAPS + PINHOLES), source="gaps"), clean=clean, mesh=mesh,
                           segment=seg)
    assert len(res.segments) == 1 and res.segments[0].ok, [s.reason for s in res.segments]
    assert res.segments[0].boundary_loops == 1
    gaps = res.mesh_report.filled_gaps
    assert len(gaps) == len(GAPS), gaps
    assert res.mesh_report.repair.pinholes_filled >= len(PINHOLES)
    for (x, y), r in GAPS:
        d = [math.hypot(g["centre"][0] - x, g["centre"][1] - y) for g in gaps]
        g = gaps[int(np.argmin(d))]
        assert min(d) < 2.0 and abs(g["centre"][2] - 40.0) < 0.3
        assert 0.5 * math.pi * r * r < g["area"] < math.pi * (r + 2 * SPACING) ** 2
        assert 2 * r - 0.5 < g["diameter_mm"] < 2 * r + 3 * SPACING
    assert res.to_dict()["mesh"]["filled_gaps"] == gaps
    # the filled surface follows the plate and the area is the plate's
    assert res.mesh_report.area == pytest.approx(part.area, rel=5e-3)
    # a 40 mm hole is a real hole: kept, not reported, the segments go around it
    res2 = scan_to_segments(scan_from_arrays(_cut(pts, [((350.0, 0.0), 20.0)]), source="hole"),
                            clean=clean, mesh=mesh, segment=seg)
    assert res2.mesh_report.boundary_loops == 2 and res2.mesh_report.filled_gaps == []
    assert len(res2.segments) >= 2 and all(s.ok and s.boundary_loops == 1 for s in res2.segments)


def test_the_gap_rule_comes_from_the_probe_width():
    m = make_part("plate").mesh
    v, t = np.asarray(m.vertices), np.asarray(m.triangles)
    c = v[t].mean(axis=1)
    holed = o3d.geometry.TriangleMesh(m.vertices, o3d.utility.Vector3iVector(t[np.hypot(*(c[:, :2] - [350, 0]).T) > 6]))
    # a 12 mm hole: a gap for the 32 mm probe (w/2 = 16), a hole for a 20 mm one (w/2 = 10)
    fixed, st = repair_mesh(holed, MeshParams(scan_width=32.0), spacing=1.0)
    assert st.holes_filled == 1 and mesh_quality(fixed).boundary_loops == 1 and st.max_gap_diameter == 16.0
    assert len(st.filled_gaps) == 1 and np.allclose(st.filled_gaps[0]["centre"], [350, 0, 40], atol=0.5)
    assert st.filled_gaps[0]["area"] == pytest.approx(math.pi * 36, rel=0.15)
    assert np.ptp(np.asarray(fixed.vertices)[:, 2]) < 1e-9  # on the plate
    fixed2, st2 = repair_mesh(holed, MeshParams(scan_width=20.0), spacing=1.0)
    assert st2.holes_filled == 0 and mesh_quality(fixed2).boundary_loops == 2 and st2.filled_gaps == []
    a = repair_mesh(holed, MeshParams(), spacing=1.0)[0]
    b = repair_mesh(holed, MeshParams(), spacing=1.0)[0]
    assert np.array_equal(np.asarray(a.vertices), np.asarray(b.vertices))
    assert np.array_equal(np.asarray(a.triangles), np.asarray(b.triangles))


def test_a_bite_out_of_the_rim_is_left_to_the_outline(plate_scan):
    _, pts = plate_scan
    clean, mesh, seg = chain_params()
    res = scan_to_segments(scan_from_arrays(_cut(pts, [((220.0, 0.0), 4.0)]), source="bite"),
                           clean=clean, mesh=mesh, segment=seg)
    assert res.mesh_report.filled_gaps == [] and res.mesh_report.boundary_loops == 1
    assert len(res.segments) == 1 and res.segments[0].ok


def _grid(nx, ny, keep, z=40.0, x0=300.0, y0=-20.0):
    x, y = np.meshgrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float))
    pts = np.column_stack([x.ravel(), y.ravel()])
    tri = Delaunay(pts).simplices
    c = pts[tri].mean(axis=1)
    tri = tri[keep(c[:, 0], c[:, 1])]
    v = np.column_stack([pts[:, 0] + x0, pts[:, 1] + y0, np.full(len(pts), z)])
    p = v[tri]
    down = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] < 0
    tri[down] = tri[down][:, [0, 2, 1]]
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(tri))
    m.remove_unreferenced_vertices()
    return m


def test_a_failing_segment_falls_back_and_the_plan_is_written(tmp_path):
    """A 2 mm hole with a 3 mm probe: a real hole (over w/2 = 1.5 mm), too short along
    either sweep (under min_feature) to be split around: the segment keeps its hole,
    the raster fallback plans it and the report says so."""
    m = _grid(61, 41, lambda x, y: ~((np.abs(x - 30) < 1.0) & (np.abs(y - 20) < 1.0)))
    segs, rep = decompose(m, chain_params(3.0, 3.0)[2])
    assert len(segs) == 1 and not segs[0].ok and "hole" in segs[0].reason
    assert segs[0].fallback == {"planner": "raster", "reason": segs[0].reason}
    assert rep.split and rep.split[0]["reason"] == segs[0].reason
    path = tmp_path / "holed.ply"
    o3d.io.write_triangle_mesh(str(path), m)
    out = tmp_path / "plan"
    assert main(["plan", str(path), "--out", str(out), "--units", "mm", "--no-rapid", "--no-refine", "--no-picture",
                 "--scan-width", "3", "--breadth", "3"]) == 0
    plan = json.loads((out / "plan.json").read_text())
    assert plan["segments"] and plan["segments"][0]["passes"]
    report = json.loads((out / "report.json").read_text())
    s0 = report["segments"][0]
    assert not s0["ok"] and s0["fallback"]["planner"] == "raster" and "hole" in s0["fallback"]["reason"]
    assert any("raster" in w and "fails the preconditions" in w for w in report["warnings"])
    assert "filled_gaps" in report
    # a closed surface is the one thing that cannot be planned at all
    sph = o3d.geometry.TriangleMesh.create_sphere(30.0, 30)
    sph.translate((350.0, 0.0, 100.0))
    segs, _ = decompose(sph)
    assert all(not s.ok and s.fallback is None for s in segs)


def test_a_folded_segment_is_re_split():
    roll = _grid(61, 95, lambda x, y: np.ones(len(x), bool), z=0.0, x0=0.0, y0=0.0)
    rv = np.asarray(roll.vertices)
    ang = rv[:, 1] / 20.0  # 3/4 of a 20 mm cylinder: folds over in its PCA plane
    rolled = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(
        np.column_stack([rv[:, 0], 20 * np.sin(ang), 20 * np.cos(ang)])), roll.triangles)
    segs, rep = decompose(rolled)
    assert len(segs) >= 2 and all(s.ok for s in segs)
    assert all(s.split and "folds over" in s.split for s in segs)
    assert rep.split and rep.split[0]["kept"]
    assert sum(s.area for s in segs) == pytest.approx(60 * 94, rel=1e-3)


def test_a_sliver_is_merged_into_the_neighbour_with_the_longest_seam():
    m = _grid(101, 61, lambda x, y: np.ones(len(x), bool))
    v, t = np.asarray(m.vertices), np.asarray(m.triangles)
    c = v[t].mean(axis=1)
    params = SegmentParams()
    assert params.footprint_area() == 320.0
    x, y = c[:, 0] - 300.0, c[:, 1] + 20.0
    # 40 x 60 | a 60 x 3 sliver (180 mm²) along the top of a 60 x 57 piece: seams 3 and 60 mm
    parts = [t[x < 40], t[(x >= 40) & (y >= 57)], t[(x >= 40) & (y < 57)]]
    from ndi_studio.surface.topology import compact

    segs = [_segment_from(*compact(v, p), 0, 0, params) for p in parts]
    rep = SegmentReport()
    out = _absorb_slivers(segs, 0, params, rep)
    assert len(out) == 2 and all(s.ok for s in out) and rep.dropped == []
    assert [round(s.area) for s in out] == [2400, 3600]  # the sliver joined the longest seam
    merged = next(s for s in out if s.merged_slivers)
    assert merged.merged_slivers[0]["area_mm2"] == pytest.approx(180.0) and merged.merged_slivers[0]["seam_mm"] > 59
    assert all(s.area >= params.footprint_area() for s in out)


def test_mesh_then_segment_equals_plan(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sim = simulate_scan(make_part("plate_hole"), ScanParams(spacing=SPACING, table=True, seed=3))
    scan = tmp_path / "scan.ply"
    o3d.io.write_point_cloud(str(scan), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sim.points)))
    assert main(["mesh", str(scan), "--out", str(tmp_path / "mesh.ply"), "--units", "mm"]) == 0
    assert main(["segment", str(tmp_path / "mesh.ply"), "--out", str(tmp_path / "segs"), "--units", "mm"]) == 0
    assert main(["plan", str(scan), "--out", str(tmp_path / "plan"), "--units", "mm", "--no-rapid", "--no-refine",
                 "--no-picture"]) == 0
    a = json.loads((tmp_path / "segs" / "segments.json").read_text())["segments"]
    b = json.loads((tmp_path / "plan" / "segments" / "segments.json").read_text())["segments"]
    assert len(a) == len(b) >= 4
    assert [s["area_mm2"] for s in a] == pytest.approx([s["area_mm2"] for s in b], rel=1e-6)
    assert all(s["ok"] for s in a) and all(s["area_mm2"] >= 320.0 for s in a)
