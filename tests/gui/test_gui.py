"""The technician's GUI: the session (no display) and a smoke test of the window under Xvfb.

Session tests drive :class:`ndi_studio.gui.session.Session` through the whole workflow
on the sample plate (2 mm scan spacing: small and fast): hand-eye calibration from
rendered ChArUco captures of a known cell, import of a scan given in that camera's
frame, meshing, segmentation, planning, refinement and export; and bad input at every
step. The smoke test runs ``ndi-studio gui``'s scripted mode on a private Xvfb screen
and checks the screenshot.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import cv2
import numpy as np
import open3d as o3d
import pytest

from ndi_studio.calibration.hand_eye import Camera, synthesize_captures
from ndi_studio.cli import gui as gui_cli
from ndi_studio.errors import NdiError
from ndi_studio.geometry import frames_from_x_z, matrix_to_quat
from ndi_studio.gui.session import Session, refine_available
from ndi_studio.gui.layers import scanmap_classes, scanmap_meshes
from ndi_studio.gui.view import pass_geometry
from ndi_studio.palette import triangle_colors
from ndi_studio.planio import read_plan
from ndi_studio.types import Pass, Plan, ProbeSpec, SegmentPlan
from tests.helpers.cells import charuco_cell

#: the whole job on generated scans: `pytest -m "not slow"` leaves these out
pytestmark = pytest.mark.slow

PLATE_LO = np.array([220.0, -90.0, 40.0])   # the sample plate's box, mm (ndi-studio sample plate)
PLATE_HI = np.array([480.0, 90.0, 40.0])


@pytest.fixture(scope="module")
def segmented(plate, tmp_path_factory) -> Session:
    """A session that has meshed and segmented the plate (tests must not change it)."""
    s = Session(out_dir=tmp_path_factory.mktemp("out"))
    for step, kw in (("scan", {"path": plate, "hand_eye": np.eye(4)}), ("mesh", {}), ("segment", {})):
        assert s.run(step, **kw).ok, s.log[-1].line()
    return s


def test_session_workflow_calibrate_to_export(plate, tmp_path):
    """Calibrate, import a camera-frame scan, mesh, segment, plan, re-plan one segment,
    refine, export: plan.json reads back and RAPID is written or its refusal surfaced."""
    T_bc, T_fb, poses = charuco_cell(n_views=8, seed=5)   # the calibration tests' known cell
    caps = synthesize_captures(tmp_path / "caps", T_bc, T_fb, poses, Camera(1400, 1400, 640, 480), (1280, 960))
    # the plate scan as that camera saw it: base-frame points taken into the camera frame
    base = np.asarray(o3d.io.read_point_cloud(str(plate)).points)
    cam_pts = (base - T_bc[:3, 3]) @ T_bc[:3, :3]
    cam_scan = tmp_path / "camera_scan.ply"
    o3d.io.write_point_cloud(str(cam_scan), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cam_pts)))

    s = Session(out_dir=tmp_path / "out")
    r = s.run("calibrate", captures=caps, out=tmp_path / "calibration" / "hand_eye.json")
    assert r.ok, r.error
    doc = json.loads((tmp_path / "calibration" / "hand_eye.json").read_text())
    assert doc["schema"] == "ndi-studio/hand_eye@1" and doc["quality"]["views_used"] == 8
    assert np.abs(np.asarray(doc["T_base_camera"])[:3, 3] - T_bc[:3, 3]).max() < 3.0

    r = s.run("scan", path=cam_scan, units="mm")
    assert r.ok, r.error
    assert s.scan.frame_source == str(tmp_path / "calibration" / "hand_eye.json")
    lo, hi = s.scan.bounds()
    assert np.abs(lo - base.min(axis=0)).max() < 4.0 and np.abs(hi - base.max(axis=0)).max() < 4.0

    assert s.run("mesh").ok and s.run("segment").ok
    assert s.segment_rows() and all("mm²" in row for row in s.segment_rows())
    r = s.run("plan")
    assert r.ok, r.error
    n_seg = len(s.plan.segments)
    assert n_seg == len(s.ok_segments()) >= 1
    f = s.figures
    assert f["coverage"] > 0.9 and f["passes"] == len(s.plan.passes()) >= 5
    labels = dict(s.figure_rows())
    assert labels["coverage"].endswith("%") and labels["passes"] == str(f["passes"])

    first = s.plan.segments[0].id
    assert s.run("plan", segment_id=first).ok
    assert len(s.plan.segments) == n_seg and s.plan.segments[0].id == first
    assert not s.run("plan", segment_id=999).ok

    planned_passes = len(s.plan.passes())
    assert refine_available()          # this build has the refinement: the step must run
    r = s.run("refine")
    assert r.ok, r.error
    assert s.refined and s.figures["coverage"] >= f["coverage"] - 1e-9
    assert len(s.plan.passes()) >= planned_passes
    assert "refinement" in s.plan.extras

    r = s.run("export", name="Plate")
    assert r.ok, r.error               # the plate lies within reach: verified RAPID (a refusal: test_clean_table)
    out = tmp_path / "out"
    back = read_plan(out / "plan.json")
    assert len(back.passes()) == len(s.plan.passes())
    assert back.extras["metrics"]["coverage"] == s.figures["coverage"]
    assert ("refinement" in back.extras) == s.refined   # as `plan` writes it
    assert (out / "mesh.ply").is_file() and (out / "segments" / "segments.json").is_file()
    mods = sorted((out / "rapid").glob("*.mod"))
    assert mods and (out / "trajectory.csv").is_file()
    assert json.loads((out / "post_report.json").read_text())["ok"] is True
    assert s.export_files["plan"] == str(out / "plan.json")
    # one transaction, as the commands: a new export replaces the whole folder
    r2 = s.run("export", name="Plate", rapid=False)
    assert r2.ok, r2.error
    final = tmp_path / "out"
    assert (final / "plan.json").is_file() and not (final / "rapid").exists()
    assert not [p for p in tmp_path.iterdir() if ".staging." in p.name or p.name.endswith(".lock")]


def test_session_bad_input_is_surfaced_and_session_recovers(plate, tmp_path):
    s = Session(out_dir=tmp_path / "out")
    r = s.run("mesh")
    assert not r.ok and "load a scan first" in r.error
    assert not s.run("plan").ok and "segment the mesh first" in s.results[-1].error
    assert not s.run("export").ok and "plan first" in s.results[-1].error
    r = s.run("scan", path=tmp_path / "missing.ply")
    assert not r.ok and "does not exist" in r.error
    (tmp_path / "empty.ply").write_bytes(b"")
    r = s.run("scan", path=tmp_path / "empty.ply")
    assert not r.ok and "empty" in r.error
    r = s.run("calibrate", captures=tmp_path / "no_captures")
    assert not r.ok and "captures.json" in r.error
    assert not s.run("frobnicate").ok
    assert s.status().startswith("frobnicate failed")
    with pytest.raises(NdiError, match="spacing"):
        s.set_options(spacing=50.0)           # d > b
    with pytest.raises(NdiError, match="positive"):
        s.set_options(scan_width=-1.0)
    assert s.probe == ProbeSpec(32.0, 10.0, 10.0)   # a refused change leaves the options alone
    assert s.scan is None and s.part is None
    assert sum(e.level == "error" for e in s.log) == 7
    # still usable: a good scan then a bad ROI, then the good ROI
    assert s.run("scan", path=plate, hand_eye=np.eye(4)).ok
    r = s.run("mesh", roi="1,2,3")
    assert not r.ok and "six" in r.error
    assert s.part is None
    assert s.run("mesh", roi="200,-100,0,500,100,100").ok and len(s.part.mesh.triangles) > 1000
    assert s.run("segment").ok and s.segments


def test_segment_layers_and_pick(segmented):
    s = segmented
    names = [layer.name for layer in s.layers()]
    assert names == ["segments"]                                     # one merged mesh
    s.selected_segment = s.segments[0].id
    sel = {layer.name: layer for layer in s.layers()}["selected_segment"]
    assert len(sel.geometry.lines) > 50                              # its outline, highlighted
    s.selected_segment = None
    c = 0.5 * (PLATE_LO + PLATE_HI)
    hit = s.pick(c + [0, 0, 300], [0, 0, -1])
    assert hit is not None and hit[0] == s.segments[0].id and abs(hit[1][2] - 40.0) < 0.5
    assert np.abs(hit[1][:2] - c[:2]).max() < 1e-6
    assert s.pick(c + [0, 400, 300], [0, 0, -1]) is None           # beside the plate
    assert s.pick(c - [0, 0, 300], [0, 0, -1]) is None             # looking away from it


def test_corner_overrides_reach_the_planner(plate, tmp_path):
    s = Session(out_dir=tmp_path)
    for step, kw in (("scan", {"path": plate, "hand_eye": np.eye(4)}), ("mesh", {}), ("segment", {})):
        assert s.run(step, **kw).ok
    sid = s.segments[0].id
    d = 25.0 * (1 - np.sqrt(0.5)) + 3.0   # 3 mm inside the middle of each 25 mm corner radius
    for x, y in ((PLATE_LO[0] + d, PLATE_LO[1] + d), (PLATE_HI[0] - d, PLATE_LO[1] + d),
                 (PLATE_HI[0] - d, PLATE_HI[1] - d), (PLATE_LO[0] + d, PLATE_HI[1] - d)):
        hit = s.pick([x, y, 200.0], [0, 0, -1])
        assert hit is not None
        s.add_corner(*hit)
    assert "(4 corners)" in s.segment_rows()[0]
    assert any(layer.name == "corners" for layer in s.layers())
    r = s.run("plan", segment_id=sid)
    assert r.ok, r.error
    diag = s.plan.segments[0].diagnostics["corners"]
    assert diag["source"] == "override" and len(diag["points"]) == 4
    first = s.corners[sid][0]
    with pytest.raises(NdiError, match="already has 4"):
        s.add_corner(sid, [350.0, 0.0, 40.0])
    s.decide("delete_corner", sid, 3)
    with pytest.raises(NdiError, match="duplicate"):                  # a click 2 mm from corner 1
        s.add_corner(sid, np.add(first, [2.0, 0.0, 0.0]))
    assert len(s.corners[sid]) == 3
    s.decide("move_corner", sid, 0, np.add(first, [0.0, 4.0, 0.0]))
    assert s.corners[sid][0][1] == pytest.approx(first[1] + 4.0)
    s.decide("undo")                                                  # the move
    s.decide("undo")                                                  # the delete
    assert s.corners[sid][0] == first and len(s.corners[sid]) == 4
    # primary edges: across the plate (along v2) instead of along its long side
    before = len(s.plan.segments[0].passes)
    s.decide("clear", None)
    s.decide("set_direction", sid, "v2")
    r = s.run("plan", segment_id=sid)
    assert r.ok, r.error
    d = s.plan.segments[0].diagnostics["direction"]
    assert d["mode"] == "v2" and d["turned"] and len(s.plan.segments[0].passes) > before
    s.decide("undo")
    assert not s.decisions.directions
    s.add_corner(sid, [350.0, 0.0, 40.0])          # the middle of the plate: far from its outline
    r = s.run("plan", segment_id=sid)
    assert not r.ok and "boundary" in r.error


def test_primary_edges_picked_in_the_view(plate, tmp_path):
    """Two clicks on opposite outline edges set the segment's primary edges (the short
    sides: the passes run along v2, between them); neighbouring edges are refused and
    keep the first pick; undo takes the picks back one by one."""
    s = Session(out_dir=tmp_path)
    for step, kw in (("scan", {"path": plate, "hand_eye": np.eye(4)}), ("mesh", {}), ("segment", {})):
        assert s.run(step, **kw).ok
    sid = s.segments[0].id
    west, east = [PLATE_LO[0] + 1.0, 0.0, 40.0], [PLATE_HI[0] - 1.0, 0.0, 40.0]
    south = [350.0, PLATE_LO[1] + 1.0, 40.0]
    assert "opposite edge" in s.decide("pick_edge", sid, west)
    assert any(layer.name == "edge_picks" for layer in s.layers())
    with pytest.raises(NdiError, match="neighbours"):
        s.decide("pick_edge", sid, south)
    assert s.decisions.edge_picks[sid] == [tuple(west)] and sid not in s.decisions.directions
    s.decide("pick_edge", sid, east)
    assert s.decisions.directions[sid] == "v2"
    r = s.run("plan", segment_id=sid)
    assert r.ok, r.error
    seg = s.plan.segments[0]
    assert seg.diagnostics["direction"]["mode"] == "v2"
    e = [np.asarray(seg.diagnostics["edges"][k]["control_points"]) for k in ("E1", "E2")]
    assert sorted(round(float(c[:, 0].mean())) for c in e) == pytest.approx([220, 480], abs=15)   # the short sides
    s.decide("undo")
    assert s.decisions.edge_picks[sid] == [tuple(west)] and sid not in s.decisions.directions
    s.decide("undo")
    assert not s.decisions.edge_picks
    s.decide("pick_edge", sid, south)
    s.decide("pick_edge", sid, [350.0, PLATE_HI[1] - 1.0, 40.0])
    assert s.decisions.directions[sid] == "v1"                        # the long sides: along v1
    s.decide("set_direction", sid, None)                              # the list's choice drops the picks
    assert not s.decisions.edge_picks and not s.decisions.directions


def _pose(points, x_dir):
    pts = np.asarray(points, dtype=float)
    R = frames_from_x_z(np.tile(x_dir, (len(pts), 1)), np.tile([0.0, 0.0, 1.0], (len(pts), 1)))
    return pts, matrix_to_quat(R)


def test_pass_geometry_known_plan():
    """Two passes (3 scan points; 4 points with one skip-ahead): 3 inspecting moves, 3 other
    moves (2 touching the skip point, 1 between passes), 1 orange point; lifted along z."""
    p1, q1 = _pose([[0, 0, 0], [10, 0, 0], [20, 0, 0]], [1, 0, 0])
    p2, q2 = _pose([[20, 30, 0], [10, 30, 0], [0, 30, 0], [-10, 30, 0]], [-1, 0, 0])
    plan = Plan(ProbeSpec(), [SegmentPlan(0, [Pass(p1, q1, [True] * 3), Pass(p2, q2, [True, False, True, True])])])
    scan, other, points, skips = pass_geometry(plan, lift=0.5)
    assert len(scan.lines) == 3 and len(other.lines) == 3
    assert sorted(map(tuple, np.asarray(scan.lines))) == [(0, 1), (1, 2), (5, 6)]
    assert sorted(map(tuple, np.asarray(other.lines))) == [(2, 3), (3, 4), (4, 5)]
    assert len(points.points) == 6 and len(skips.points) == 1
    assert np.allclose(np.asarray(skips.points), [[10, 30, 0.5]])
    assert np.allclose(np.asarray(scan.points)[:, 2], 0.5)


def test_the_planner_decisions_are_drawn():
    """Corners, both Bézier edges and their control polygons of an edge-fit plan, from
    its diagnostics; a raster segment adds nothing."""
    from ndi_studio.edgefit.planner import plan_segment
    from ndi_studio.gui.view import decision_geometry
    from tests.helpers.planner_meshes import panel, rectangle

    seg = plan_segment(panel(rectangle(200, 100)), ProbeSpec())
    plan = Plan(ProbeSpec(), [seg, SegmentPlan(1, [], {"method": "raster"})])
    corners, edges, polys, ctrls = decision_geometry(plan, lift=1.0, samples=50)
    c = np.asarray(corners.points)
    assert len(c) == 4 and np.allclose(np.sort(np.abs(c[:, 0] - c[:, 0].mean())), 100.0, atol=2.0)
    assert len(edges.lines) == 2 * 49
    n_ctrl = sum(len(seg.diagnostics["edges"][k]["control_points"]) for k in ("E1", "E2"))
    assert len(ctrls.points) == n_ctrl and len(polys.lines) == n_ctrl - 2
    assert np.allclose(np.asarray(edges.points)[:, 2], np.asarray(edges.points)[:, 2].mean(), atol=0.5)


def test_the_review_list_holds_the_uncovered_patches_and_the_filled_gaps():
    from types import SimpleNamespace

    from ndi_studio.gui.texts import PanelText

    unc = [{"area_mm2": 12.0, "bbox": [[0, 0, 0], [4, 3, 0]], "reason": "edge"},
           {"area_mm2": 40.0, "bbox": [[10, 0, 0], [20, 4, 0]], "reason": "low_yield"}]
    plan = Plan(ProbeSpec(), [SegmentPlan(3, [], {"uncovered": unc})])
    gaps = [{"area": 30.0, "diameter_mm": 6.0, "centre": [50.0, 5.0, 1.0]}]
    fake = SimpleNamespace(plan=plan, job=SimpleNamespace(part=SimpleNamespace(mesh_report=SimpleNamespace(
        filled_gaps=gaps))))
    items = PanelText.review_items(fake)
    assert [t for t, _ in items] == ["uncovered 40 mm², segment 3: low_yield", "uncovered 12 mm², segment 3: edge",
                                     "data gap 30 mm², 6 mm across: filled, not measured"]
    assert items[2][1] == [[47.0, 2.0, -2.0], [53.0, 8.0, 4.0]]


def test_scanmap_classes_share_one_mesh():
    m = o3d.geometry.TriangleMesh.create_box(10, 10, 1)      # 12 triangles
    count = np.array([0, 1, 2, 3, 1, 1, 0, 2, 1, 1, 1, 1])
    parts = dict(scanmap_meshes(m, count))
    assert list(parts) == ["uninspected", "once", "several"]
    assert [len(parts[k].triangles) for k in parts] == [2, 7, 3]
    tri, v = np.asarray(m.triangles), np.asarray(m.vertices)
    for name, sel in (("uninspected", count == 0), ("once", count == 1), ("several", count >= 2)):
        got = np.asarray(parts[name].vertices)[np.asarray(parts[name].triangles)]
        assert np.allclose(np.sort(got.reshape(len(got), -1), axis=0),
                           np.sort(v[tri[sel]].reshape(int(sel.sum()), -1), axis=0))
        cols = np.asarray(parts[name].vertex_colors)          # the class colour, shaded 60-100 %
        want = triangle_colors(count[sel])[0]
        k = np.linalg.norm(cols, axis=1) / np.linalg.norm(want)
        assert np.allclose(cols, k[:, None] * want) and k.min() >= 0.6 - 1e-9 and k.max() <= 1 + 1e-9
    with pytest.raises(ValueError):
        scanmap_meshes(m, count[:-1])


def test_scene_stays_within_the_triangle_budget_without_cracks():
    """A large mesh's scan map is decimated once for all classes: at most the budget,
    every class where the full mesh has it, and the classes share their border
    vertices (no crack between them)."""
    big = o3d.geometry.TriangleMesh.create_sphere(50.0, resolution=200)     # 79,600 triangles
    c = np.asarray(big.triangles)
    z = np.asarray(big.vertices)[c].mean(axis=1)[:, 2]
    count = np.where(z > 10, 2, np.where(z > -10, 1, 0))
    v, t, cls = scanmap_classes(big, count, budget=20000)
    assert len(t) <= 20000
    zc = v[t].mean(axis=1)[:, 2]
    far = np.abs(np.abs(zc) - 10) > 3                               # away from the class borders
    assert far.sum() > 1000 and np.array_equal(cls[far], np.where(zc[far] > 10, 2, np.where(zc[far] > -10, 1, 0)))
    parts = scanmap_meshes(big, count, budget=20000)
    assert len(parts) == 3
    borders = [set(map(tuple, np.asarray(p.vertices).round(9))) for _, p in parts]
    assert len(borders[0] & borders[1]) > 50 and len(borders[1] & borders[2]) > 50   # shared border vertices
    assert sum(len(p.triangles) for _, p in parts) == len(t)


def test_gui_cli_refuses_bad_arguments_without_a_display(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert gui_cli.main(["--script", "mesh,bogus"]) == 2
    assert "unknown step(s) bogus" in capsys.readouterr().err
    assert gui_cli.main(["--script", "calibrate"]) == 2
    assert "--captures" in capsys.readouterr().err
    assert gui_cli.main(["--screenshot", "shot.jpg"]) == 2
    assert gui_cli.main(["--size", "10x10"]) == 2
    assert gui_cli.main([]) == 2
    assert "no display" in capsys.readouterr().err


# ------------------------------------------------------------------------------ under Xvfb
def _run_gui(display, cwd, *args, timeout=600):
    env = dict(os.environ, DISPLAY=display)
    return subprocess.run([sys.executable, "-m", "ndi_studio.cli.gui", *map(str, args)], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def test_gui_scripted_screenshot_under_xvfb(xvfb_display, plate, tmp_path):
    """Mesh, segment, the plate's short sides picked as primary edges, plan, export: the
    plan runs between them and the screenshot shows the scan map."""
    png = tmp_path / "gui.png"
    args = ("--out", tmp_path / "out", "--script", "mesh,segment,select:0,edge:221;0;40,edge:479;0;40,plan,export",
            "--screenshot", png, "--size", "1200x800", "--timeout", "200")
    r = _run_gui(xvfb_display, tmp_path, plate, *args)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "plan: ok" in r.stdout and "window 1200x800 (X11)" in r.stdout
    doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert doc["segments"][0]["direction"]["mode"] == "v2"          # between the two picked short sides
    img = cv2.imread(str(png))[:, :, ::-1].astype(int)
    assert img.shape == (800, 1200, 3)
    assert img.std() > 20.0                               # not blank
    view = img[:, :700]                                   # the 3-D view, left of the panel
    green = (view[:, :, 1] > view[:, :, 0] + 60) & (view[:, :, 1] > view[:, :, 2] + 60)
    assert green.mean() > 0.03                            # the scan map is drawn (inspected once)
    panel = img[100:700, 1000:]
    assert panel.mean() < 110                             # the dark side panel is there


def test_gui_scripted_error_is_reported_under_xvfb(xvfb_display, tmp_path):
    png = tmp_path / "err.png"
    r = _run_gui(xvfb_display, tmp_path, tmp_path / "missing.ply", "--script", "mesh", "--screenshot", png,
                 "--size", "1000x700")
    assert r.returncode == 2
    assert "scan: FAILED" in r.stdout and "does not exist" in r.stderr
    img = cv2.imread(str(png))
    assert img.shape == (700, 1000, 3) and img.std() > 10.0


def test_gui_calibration_reaches_the_scan_under_xvfb(xvfb_display, plate, tmp_path):
    """Calibrate to a path of one's own, then Load scan with the hand-eye field as the
    window leaves it: the scan is taken into the base frame by that calibration."""
    T_bc, T_fb, poses = charuco_cell(n_views=10, seed=5)
    caps = synthesize_captures(tmp_path / "caps", T_bc, T_fb, poses, Camera(1400, 1400, 640, 480), (1280, 960))
    base = np.asarray(o3d.io.read_point_cloud(str(plate)).points)
    cam_scan = tmp_path / "camera_scan.ply"
    o3d.io.write_point_cloud(str(cam_scan), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(
        (base - T_bc[:3, 3]) @ T_bc[:3, :3])))
    he = tmp_path / "cell_a" / "hand_eye.json"
    args = (cam_scan, "--script", "calibrate,scan", "--captures", caps, "--calibration-out", he,
            "--screenshot", tmp_path / "cal.png", "--size", "1000x700", "--timeout", "200")
    r = _run_gui(xvfb_display, tmp_path, *args)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "calibrate: ok: good: 10 views" in r.stdout
    assert f"frame: {he}" in r.stdout


def test_a_cancelled_step_leaves_the_session_as_it_was(segmented, tmp_path):
    """Cancel lands inside the running step (a worker thread, as in the window); the
    session is put back: the segments stay, no plan, and the next step runs."""
    import threading
    import time

    s = Session(out_dir=tmp_path)
    for step, kw in (("scan", {"path": segmented.scan_path, "hand_eye": np.eye(4)}), ("mesh", {}), ("segment", {})):
        assert s.run(step, **kw).ok
    for wait_s in (0.3, 0.1, 0.0):
        segs, version = list(s.segments), s.view_version
        out = {}
        t = threading.Thread(target=lambda: out.setdefault("r", s.run("plan")))
        t.start()
        deadline = time.monotonic() + 30
        while s.progress() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(wait_s)
        assert s.progress() is not None and "plan" in s.progress().line()
        assert s.cancel()
        t.join(60)
        r = out["r"]
        if r.ok and wait_s > 0.0:     # the step (now ~2 s) passed its last check before the cancel: again, sooner
            assert s.run("segment").ok
            continue
        break
    assert r.cancelled and not r.ok and "cancelled" in r.error
    assert s.plan is None and s.segments == segs and s.view_version >= version
    assert not s.busy and s.progress() is None and not s.cancel()   # nothing runs now
    assert s.run("plan").ok and s.plan is not None
