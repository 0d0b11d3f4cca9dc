"""Segmentation: Morse-style decomposition and the planner's preconditions, on the
sample parts (true and scanned), constructed shapes with known answers and real data."""

from __future__ import annotations

import json

import numpy as np
import open3d as o3d
import pytest

from ndi_studio.cli import main
from ndi_studio.errors import NdiError
from ndi_studio.job.chain import scan_to_segments
from ndi_studio.samples.parts import PART_NAMES, make_part
from ndi_studio.samples.scanner import ScanParams, simulate_scan
from ndi_studio.scan.importer import load_scan, scan_from_arrays
from ndi_studio.segment.decomposition import SegmentParams, check_segment, decompose, segment_mesh
from tests.helpers.segment_meshes import keep_grid_mesh, mesh_area


@pytest.mark.parametrize("name", [n for n in PART_NAMES if n != "plate_hole"])
def test_sample_parts_stay_one_segment(name):
    part = make_part(name)
    segs = segment_mesh(part.mesh)
    assert len(segs) == 1
    s = segs[0]
    assert s.ok and s.reason is None and s.boundary_loops == 1
    assert s.area == pytest.approx(part.area, rel=1e-3)
    assert s.eigenvalues[0] >= s.eigenvalues[1] >= s.eigenvalues[2] >= 0
    assert np.allclose(s.axes @ s.axes.T, np.eye(3), atol=1e-9) and np.linalg.det(s.axes) == pytest.approx(1.0)
    assert s.axes[2] @ [0, 0, 1] > 0  # v3 on the probe side


def test_plate_hole_gives_cells_around_the_hole_covering_the_plate():
    part = make_part("plate_hole")
    segs, rep = decompose(part.mesh)
    assert len(segs) == 4  # before, above, below and after the hole (Boustrophedon cells)
    assert all(s.ok for s in segs) and all(s.boundary_loops == 1 for s in segs)
    assert sum(s.area for s in segs) == pytest.approx(mesh_area(part.mesh), rel=1e-9)
    # the two critical planes pass through the hole's ends along the sweep axis (~x):
    # the first cell ends at the hole's first point, the last starts at its last
    crit = rep.components[0]["critical_positions_mm"]
    assert len(crit) == 2
    axis = np.asarray(rep.components[0]["axis"])
    hole = part.boundary[1]
    tip0, tip1 = hole[np.argmin(hole @ axis)], hole[np.argmax(hole @ axis)]
    assert np.linalg.norm(tip0 - [360.0, 15.0, 35.0]) < 1.0 and np.linalg.norm(tip1 - [420.0, 15.0, 35.0]) < 1.0
    first, last = np.asarray(segs[0].mesh.vertices), np.asarray(segs[-1].mesh.vertices)
    # (the analytic outline is sampled finer than the ~1 mm mesh: tolerance 0.6 mm)
    assert np.linalg.norm(first - tip0, axis=1).min() < 0.6 and np.linalg.norm(last - tip1, axis=1).min() < 0.6
    assert abs((first @ axis).max() - tip0 @ axis) < 0.6 and abs(tip1 @ axis - (last @ axis).min()) < 0.6
    # every point of the plate is in exactly one cell: cells do not overlap, union = plate
    cen = np.vstack([np.asarray(s.mesh.vertices)[np.asarray(s.mesh.triangles)].mean(axis=1) for s in segs])
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(part.mesh))
    assert scene.compute_distance(o3d.core.Tensor(cen.astype(np.float32))).numpy().max() < 1e-4
    # segments run in sweep order along the primary axis
    firsts = [float(np.asarray(s.mesh.vertices)[:, 0].min()) for s in segs]
    assert firsts[0] == min(firsts) and firsts[-1] == max(firsts)


def test_comb_notch_cells_and_small_cell_merging():
    """A 100 x 60 mm plate with a 10 mm slot from x = 50 to the end: the sweep along x
    sees one piece, then two (the slot opens). Without merging: three cells; with the
    default minimum (2 x 32² mm²) the two 50 x 25 arms merge back."""
    comb = keep_grid_mesh(lambda x, y: ~((x > 50) & (y > 25) & (y < 35)))
    segs0 = segment_mesh(comb, SegmentParams(min_cell_area=0.0, notch_cuts=False))   # the sweep alone
    assert len(segs0) == 3 and all(s.ok for s in segs0)
    assert sorted(round(s.area) for s in segs0) == [1250, 1250, 3000]
    segs1 = segment_mesh(comb, SegmentParams(notch_cuts=False))
    assert len(segs1) == 1 and segs1[0].ok
    assert segs1[0].area == pytest.approx(mesh_area(comb), rel=1e-9)


def test_u_shape_across_the_sweep_is_one_segment():
    """A notch that opens across the sweep does not change the piece count: not convex,
    but well posed (the paper does not require convex segments)."""
    u = keep_grid_mesh(lambda x, y: ~((x > 30) & (x < 70) & (y > 20)))
    segs = segment_mesh(u)
    assert len(segs) == 1 and segs[0].ok


def test_preconditions_catch_holes_folds_and_closed_surfaces():
    ph = make_part("plate_hole").mesh
    v, t = np.asarray(ph.vertices), np.asarray(ph.triangles)
    c = check_segment(v, t)
    assert not c["ok"] and "hole" in c["reason"] and c["boundary_loops"] == 2
    # a sheet rolled into 3/4 of a cylinder: one loop, but its projection folds over
    roll = keep_grid_mesh(lambda x, y: np.ones(len(x), bool), nx=61, ny=95, h=1.0)
    rv = np.asarray(roll.vertices)
    ang = rv[:, 1] / 20.0  # 94 mm around a 20 mm radius = 270 degrees
    rolled = np.column_stack([rv[:, 0], 20 * np.sin(ang), 20 * np.cos(ang)])
    c = check_segment(rolled, np.asarray(roll.triangles))
    assert not c["ok"] and "folds over" in c["reason"] and c["boundary_loops"] == 1
    # a closed sphere: no boundary
    sph = o3d.geometry.TriangleMesh.create_sphere(10.0, 20)
    c = check_segment(np.asarray(sph.vertices), np.asarray(sph.triangles))
    assert not c["ok"] and "closed" in c["reason"]
    # two pieces
    two = keep_grid_mesh(lambda x, y: (x < 20) | (x > 40), nx=61, ny=21)
    c = check_segment(np.asarray(two.vertices), np.asarray(two.triangles))
    assert not c["ok"] and "2 disconnected" in c["reason"]
    # a disc that folds back on itself only far away (an S whose layers overlap in plan
    # view). 40 mm wide against a 10 mm fold height, so PCA's second axis is clearly y on
    # every machine (a 10 mm wide strip made y and z a numerical tie)
    s_shape = keep_grid_mesh(lambda x, y: np.ones(len(x), bool), nx=121, ny=41)
    sv = np.asarray(s_shape.vertices)
    xs = sv[:, 0]
    # 0..60 along +x at z=0, then a half-turn of radius 5 upwards, then back along -x at z=10
    theta = np.clip((xs - 60) / 5.0, 0, np.pi)
    bent = np.where(xs <= 60, xs, np.where(xs < 60 + 5 * np.pi, 60 + 5 * np.sin(theta), 60 - (xs - 60 - 5 * np.pi)))
    bz = np.where(xs <= 60, 0.0, np.where(xs < 60 + 5 * np.pi, 5 - 5 * np.cos(theta), 10.0))
    sxyz = np.column_stack([bent, sv[:, 1], bz])
    ext = np.sort(np.linalg.svd(sxyz - sxyz.mean(axis=0), compute_uv=False))[::-1]
    assert ext[1] > 1.5 * ext[2]  # no tie between the second and third PCA axes
    c = check_segment(sxyz, np.asarray(s_shape.triangles))
    assert not c["ok"] and "folds over" in c["reason"] and c["boundary_loops"] == 1


def test_failing_segments_are_reported_not_dropped():
    ring = keep_grid_mesh(lambda x, y: np.hypot(x - 50, y - 30) > 10)  # plate with a hole
    holed = decompose(ring, SegmentParams(min_cell_area=0.0))[0]
    assert len(holed) >= 2 and all(s.ok for s in holed)
    # a closed surface cannot be made well posed by a sweep: it is reported
    sph = o3d.geometry.TriangleMesh.create_sphere(10.0, 20)
    segs = segment_mesh(sph)
    assert segs and not all(s.ok for s in segs)
    assert all((s.reason is None) == s.ok for s in segs)


def test_decomposition_is_deterministic():
    part = make_part("plate_hole")
    a = decompose(part.mesh)[0]
    b = decompose(o3d.geometry.TriangleMesh(part.mesh))[0]
    assert [s.to_dict() for s in a] == [s.to_dict() for s in b]
    for x, y in zip(a, b):
        assert np.array_equal(np.asarray(x.mesh.vertices), np.asarray(y.mesh.vertices))
        assert np.array_equal(np.asarray(x.mesh.triangles), np.asarray(y.mesh.triangles))


def test_no_faces_is_an_error_and_the_next_mesh_still_works():
    empty = o3d.geometry.TriangleMesh()
    empty.vertices = o3d.utility.Vector3dVector(np.random.default_rng(0).random((50, 3)))
    with pytest.raises(NdiError, match="no faces"):
        segment_mesh(empty)
    assert len(segment_mesh(make_part("taper").mesh)) == 1


def test_scanned_parts_through_the_whole_chain():
    """Scan -> clean -> mesh -> segments on a coarser scan (speed): plate_hole gives
    cells whose union is the meshed plate, a part without a hole one segment."""
    for name, n_min in (("plate_hole", 2), ("stiffener", 1)):
        part = make_part(name)
        sim = simulate_scan(part, ScanParams(spacing=1.0, table=True, seed=4))
        res = scan_to_segments(scan_from_arrays(sim.points, source=name))
        segs = res.segments
        assert all(s.ok for s in segs), [s.reason for s in segs]
        assert len(segs) >= n_min if name == "plate_hole" else len(segs) == 1
        assert sum(s.area for s in segs) == pytest.approx(res.mesh_report.area, rel=1e-6)
        assert res.segment_report.failed == 0
        d = res.to_dict()
        assert d["segments"][0]["pca"]["eigenvalues"][0] > 0 and "clean" in d


def test_real_plane_with_big_hole(shared_data):
    path = shared_data / "real" / "plane_big_hole.ply"
    scan = load_scan(path, hand_eye=np.eye(4))
    assert scan.units_read == "m" and scan.is_mesh  # 0.66 m across: metres
    segs = segment_mesh(scan.to_mesh())
    assert len(segs) == 2 and all(s.ok for s in segs)  # the two strips either side of the gap
    assert sum(s.area for s in segs) == pytest.approx(mesh_area(scan.to_mesh()), rel=1e-9)
    assert all(s.extent[0] > 600 for s in segs)  # each runs the whole 0.66 m length


def test_cli_segment_writes_segments_and_json(tmp_path, capsys):
    mesh_path = tmp_path / "ph.ply"
    o3d.io.write_triangle_mesh(str(mesh_path), make_part("plate_hole").mesh)
    out = tmp_path / "seg"
    out.mkdir()
    (out / "segment_07.ply").write_text("stale")
    assert main(["segment", str(mesh_path), "--out", str(out)]) == 0
    assert "4 segment(s), 4 pass" in capsys.readouterr().out
    doc = json.loads((out / "segments.json").read_text())
    assert doc["schema"] == "ndi-studio/segments@1" and doc["units"] == "mm" and doc["frame"] == "robot_base"
    assert [s["file"] for s in doc["segments"]] == [f"segment_{i:02d}.ply" for i in range(4)]
    for s in doc["segments"]:
        assert s["ok"] and s["area_mm2"] > 2048 and len(s["pca"]["axes"]) == 3 and len(s["pca"]["eigenvalues"]) == 3
        assert s["boundary_length_mm"] > 0
        m = o3d.io.read_triangle_mesh(str(out / s["file"]))
        assert len(m.triangles) == s["triangles"]
    assert not (out / "segment_07.ply").exists()
    first = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["segment", str(mesh_path), "--out", str(out)]) == 0
    assert {p.name: p.read_bytes() for p in out.iterdir()} == first  # byte-identical
    # bad input: exit 2, message, nothing written
    (tmp_path / "pts.xyz").write_text("0 0 0\n" * 400)
    assert main(["segment", str(tmp_path / "pts.xyz"), "--out", str(tmp_path / "o2")]) == 2
    assert "not a mesh" in capsys.readouterr().err and not (tmp_path / "o2").exists()
