"""Notch cuts (segment/notch_cuts.py): parts split at the reflex corners of their
outline before the Morse sweep, on constructed shapes with hand-worked answers and on
a simulated scan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndi_studio.config import default_cell
from ndi_studio.coverage import SurfaceModel, judge
from ndi_studio.edgefit.planner import EdgeFitParams, plan_segments
from ndi_studio.job.chain import scan_to_segments
from ndi_studio.samples import parts as P
from ndi_studio.samples.scanner import ScanParams, simulate_scan
from ndi_studio.scan.importer import scan_from_arrays
from ndi_studio.segment.decomposition import SegmentParams, decompose, segment_mesh
from ndi_studio.segment.notch_cuts import NotchParams, reflex_corners
from tests.helpers.segment_meshes import keep_grid_mesh, mesh_area


def _centroids(seg):
    v, t = np.asarray(seg.mesh.vertices), np.asarray(seg.mesh.triangles)
    return v[t].mean(axis=1)


def test_l_plate_is_cut_along_the_shorter_edge_continuation():
    """200 x 160 plate without its x > 110, y > 60 quarter: from the corner (110, 60)
    the vertical cut down to y = 0 is 60 mm, the horizontal one to x = 0 is 110 mm:
    the vertical one is made, leaving a 110 x 160 and a 90 x 60 rectangle."""
    m = keep_grid_mesh(lambda x, y: ~((x > 110) & (y > 60)), nx=201, ny=161)
    segs, rep = decompose(m)
    assert len(segs) == 2 and all(s.ok for s in segs)
    assert sum(s.area for s in segs) == pytest.approx(mesh_area(m), rel=1e-9)
    assert sorted(round(s.area) for s in segs) == [90 * 60, 110 * 160]
    for s in segs:
        c = _centroids(s)
        assert c[:, 0].max() < 110.0 + 1e-3 or c[:, 0].min() > 110.0 - 1e-3     # split along x = 110
    cut, = rep.components[0]["notch_cuts"]
    assert cut["length_mm"] == pytest.approx(60.0, abs=1.0)
    assert abs(cut["direction"][1]) == pytest.approx(1.0, abs=1e-3)
    # switched off: the sweep alone keeps the L whole (it is monotone along both axes)
    assert len(segment_mesh(m, SegmentParams(notch_cuts=False))) == 1


def test_t_plate_takes_the_cut_that_joins_both_corners():
    """A T: 240 x 60 bar on an 80 x 120 stem. Each inner corner's shortest cut is
    the 60 mm one up through the bar, but the 80 mm cut from corner to corner
    resolves both: one cut, bar and stem."""
    m = keep_grid_mesh(lambda x, y: (y > 120) | ((x > 80) & (x < 160)), nx=241, ny=181)
    segs, rep = decompose(m)
    assert len(rep.components[0]["notch_cuts"]) == 1
    assert sorted(round(s.area) for s in segs) == [80 * 120, 240 * 60]


def test_u_plate_gets_two_cuts_and_three_rectangles():
    m = keep_grid_mesh(lambda x, y: ~((x > 60) & (x < 180) & (y > 80)), nx=241, ny=161)
    segs, rep = decompose(m)
    assert len(rep.components[0]["notch_cuts"]) == 2
    # 60 mm cuts from the inner corners outwards along y = 80: two arms and the base
    assert sorted(round(s.area) for s in segs) == [60 * 80, 60 * 80, 240 * 80]
    assert all(s.ok for s in segs)


def _outline(loop_pieces, n=4096):
    xy = np.vstack([pc(np.linspace(0, 1, n // len(loop_pieces), endpoint=False)) for pc in loop_pieces])
    return xy, np.column_stack([xy, np.zeros(len(xy))])


def test_corner_detection_rounded_corner_yes_gentle_curve_no():
    # an L with a 12 mm inner fillet: a corner (turns ~90° within the chord)
    r = 12.0
    fillet = [P.line((0, 0), (200, 0)), P.line((200, 0), (200, 60)), P.line((200, 60), (110 + r, 60)),
              P.arc((110 + r, 60 + r), r, -math.pi / 2, -math.pi), P.line((110, 60 + r), (110, 160)),
              P.line((110, 160), (0, 160)), P.line((0, 160), (0, 0))]
    xy, p = _outline(fillet)
    cs = reflex_corners(xy, p, NotchParams())
    assert len(cs) == 1 and np.linalg.norm(cs[0].xy - [110 + r * (1 - math.sqrt(0.5)), 60 + r * (1 - math.sqrt(0.5))]) < 3
    # both edge lines run along the straight edges, clear of the fillet
    (o1, d1), (o2, d2) = cs[0].lines
    assert abs(o1[1] - 60.0) < 1e-6 and d1 @ [-1, 0] == pytest.approx(1.0)
    assert abs(o2[0] - 110.0) < 1e-6 and d2 @ [0, -1] == pytest.approx(1.0)
    # a plate with a shallow 300 mm radius bite out of one side: no corner (only the
    # bite's ends turn inwards, by 23°)
    a = math.asin(100 / 300.0)
    bite = [P.line((0, 0), (200, 0)), P.line((200, 0), (200, 160)),
            P.arc((100, 160 + 300 * math.cos(a)), 300, -math.pi / 2 + a, -math.pi / 2 - a),
            P.line((0, 160), (0, 0))]
    xy, p = _outline(bite)
    assert reflex_corners(xy, p, NotchParams()) == []


def test_small_side_is_not_cut_off():
    """A 4 mm step in a plate's side: a reflex corner, but every cut from it leaves a
    side under 2 w² (or runs along the whole part): the plate stays one segment."""
    m = keep_grid_mesh(lambda x, y: ~((x > 150) & (y > 116)), nx=201, ny=121)
    segs, rep = decompose(m)
    assert len(segs) == 1 and "notch_cuts" not in rep.components[0]


@pytest.fixture(scope="module")
def scanned_l():
    loop = [P.line(a, b) for a, b in zip([(-110, -90), (110, -90), (110, -10), (0, -10), (0, 90), (-110, 90)],
                                         [(110, -90), (110, -10), (0, -10), (0, 90), (-110, 90), (-110, -90)])]
    surf = P.ParamSurface(lambda uv: np.column_stack([350 + uv[:, 0], uv[:, 1], np.full(len(uv), 40.0)]))
    part = P.build_part("lshape", "L plate", [loop], surf, 220 * 80 + 110 * 100)
    sim = simulate_scan(part, ScanParams(spacing=1.0))
    return part, scan_to_segments(scan_from_arrays(sim.points, source="lshape"),
                                  segment=SegmentParams(scan_width=32.0))


def test_scanned_l_plate_gives_two_rectangles_with_straight_passes(scanned_l):
    part, res = scanned_l
    segs = [s for s in res.segments if s.ok]
    assert len(res.segments) == 2 and len(segs) == 2
    assert sum(s.area for s in segs) == pytest.approx(part.area, rel=0.01)
    probe = default_cell().probe_spec()
    plan = plan_segments([s.mesh for s in segs], probe, EdgeFitParams())
    # every pass runs along x or y (the rectangles' sides), not across the L
    for seg in plan.segments:
        for p in seg.passes:
            d = p.points[-1] - p.points[0]
            d = d[:2] / np.linalg.norm(d[:2])
            assert max(abs(d[0]), abs(d[1])) > math.cos(math.radians(3.0))
    r = judge(SurfaceModel.from_mesh(part.mesh), plan, default_cell().speeds)
    assert r.coverage > 0.97 and r.edge_coverage > 0.95


def test_segment_command_cuts_notches_unless_told_not_to(tmp_path):
    import json

    import open3d as o3d

    from ndi_studio.cli import main

    m = keep_grid_mesh(lambda x, y: ~((x > 110) & (y > 60)), nx=201, ny=161)
    path = tmp_path / "l.ply"
    o3d.io.write_triangle_mesh(str(path), m)
    assert main(["segment", str(path), "--out", str(tmp_path / "cut")]) == 0
    rep = json.loads((tmp_path / "cut" / "segments.json").read_text())
    assert len(rep["segments"]) == 2
    assert main(["segment", str(path), "--out", str(tmp_path / "whole"), "--no-notch-cuts"]) == 0
    assert len(json.loads((tmp_path / "whole" / "segments.json").read_text())["segments"]) == 1


def test_a_slit_is_not_a_notch():
    """A 2 mm slit 60 mm into a plate's side: the outline reverses there (a turn near
    180°, as at the slits and spikes of a ragged scanned outline), which is not an
    inner corner to cut from."""
    m = keep_grid_mesh(lambda x, y: ~((x > 99) & (x < 101) & (y > 60)), nx=201, ny=121)
    segs, rep = decompose(m)
    assert "notch_cuts" not in rep.components[0]
