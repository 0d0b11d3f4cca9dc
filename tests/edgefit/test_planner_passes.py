"""Passes (Algorithm 1), poses and order on synthetic segments with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndi_studio.coverage import SurfaceModel, column_holds
from ndi_studio.surface.ordering import boustrophedon, order_segments, reverse_pass
from ndi_studio.edgefit.planner import EdgeFitParams, plan_segment, plan_segments
from ndi_studio.surface.poses import SurfaceQuery, pose_frames, travel_directions
from ndi_studio.errors import NdiError
from ndi_studio.geometry import quat_to_matrix
from ndi_studio.planio import dumps_plan
from ndi_studio.types import Pass, ProbeSpec
from tests.helpers.planner_meshes import cylinder_height, ellipse, panel, rectangle

PROBE = ProbeSpec()
# Algorithm 1 alone: these tests count and space the passes between the edges
# (the headlands along the end edges are tested in test_planner_headlands.py)
LAYOUT = EdgeFitParams.from_dict(dict(headlands=False))


@pytest.fixture(scope="module")
def flat_plan():
    m = panel(rectangle(240, 200, cx=350), h=2.0)
    return m, plan_segment(m, PROBE, LAYOUT)


@pytest.fixture(scope="module")
def curved():
    R, half = 150.0, 95.0
    m = panel(rectangle(200, 2 * half, cx=350), height=cylinder_height(R, 60.0), h=1.5)
    return m, R, plan_segment(m, PROBE, LAYOUT)


def _frames(p: Pass) -> np.ndarray:
    return quat_to_matrix(p.quats)


def test_flat_plate_passes_sit_w_over_2_inside_the_long_edges_and_alternate(flat_plan):
    m, seg = flat_plan
    d = seg.diagnostics
    assert d["n_passes"] == 7 and not d["fallback"] and d["corners"]["source"] == "detected"
    assert len(seg.passes) == 7
    ys = [float(np.mean(p.points[:, 1])) for p in seg.passes]
    assert ys[0] == pytest.approx(-100 + 16, abs=0.05) and ys[-1] == pytest.approx(100 - 16, abs=0.05)
    # the passes between sit w − 1 mm apart about the middle; the slack goes to the
    # outer gaps (168 mm between the edge passes: 22 + 4 × 31 + 22)
    assert np.allclose(np.diff(ys), [22, 31, 31, 31, 31, 22], atol=0.05)
    for k, p in enumerate(seg.passes):
        direction = np.sign(p.points[-1, 0] - p.points[0, 0])
        assert direction == (1 if k % 2 == 0 else -1)                   # boustrophedon
        x = _frames(p)[:, :, 0]
        assert np.all(np.sum(x[:-1] * np.diff(p.points, axis=0), axis=1) > 0)   # x = travel
        # steps d = breadth, the last one (in +v1 order) shorter
        steps = np.linalg.norm(np.diff(p.points, axis=0), axis=1)
        if direction < 0:
            steps = steps[::-1]
        assert np.allclose(steps[:-1], 10.0, atol=1e-6) and steps[-1] <= 10.0 + 1e-9
        # ends: the footprint is on the part (b/2 from the short edges, less the margin)
        assert min(p.points[0, 0], p.points[-1, 0]) == pytest.approx(230 + 5, abs=0.5)
        assert max(p.points[0, 0], p.points[-1, 0]) == pytest.approx(470 - 5, abs=0.5)


def test_every_pass_end_holds_the_water_column(flat_plan, curved):
    for m, seg in (flat_plan, (curved[0], curved[2])):
        sm = SurfaceModel(np.asarray(m.vertices), np.asarray(m.triangles))
        ends = [(p.points[[0, -1]], _frames(p)[[0, -1]]) for p in seg.passes]
        pts = np.vstack([e[0] for e in ends])
        rot = np.concatenate([e[1] for e in ends])
        assert column_holds(sm, pts, rot, PROBE).holds.all()
        # and a step further out it would not
        out = pts - 1.5 * rot[:, :, 0] * np.tile([1, -1], len(ends))[:, None]
        assert not column_holds(sm, out, rot, PROBE).holds.any()


def test_poses_are_orthonormal_unit_quaternions_with_z_the_true_normal(curved):
    m, R, seg = curved
    axis_z = 60.0 - R
    for p in seg.passes:
        assert np.allclose(np.linalg.norm(p.quats, axis=1), 1.0, atol=1e-12)
        F = _frames(p)
        assert np.allclose(np.einsum("pji,pjk->pik", F, F), np.eye(3), atol=1e-9)
        assert np.allclose(np.linalg.det(F), 1.0)
        # on the surface, and z = the cylinder's radial direction within 1°
        r = p.points[:, 1:] - [0.0, axis_z]
        assert np.allclose(np.linalg.norm(r, axis=1), R, atol=0.05)
        true_n = np.column_stack([np.zeros(len(r)), r / np.linalg.norm(r, axis=1, keepdims=True)])
        ang = np.degrees(np.arccos(np.clip(np.sum(F[:, :, 2] * true_n, axis=1), -1, 1)))
        assert ang.max() < 1.0


def test_curved_panel_passes_are_shifted_and_spaced_over_the_surface(curved):
    m, R, seg = curved
    d = seg.diagnostics
    arc = 2 * R * math.asin(95 / R)
    assert d["n_passes"] == math.ceil(arc / 32) == 7
    assert d["curvilinear_width_mm"] > d["projected_width_mm"] + 10
    axis_z = 60.0 - R
    phi = sorted(float(np.mean(np.arctan2(p.points[:, 1], p.points[:, 2] - axis_z))) for p in seg.passes)
    s = R * np.array(phi)                        # arc-length positions across the panel
    assert s[0] == pytest.approx(-arc / 2 + 16, abs=0.3)    # shifted w/2 over the surface
    assert s[-1] == pytest.approx(arc / 2 - 16, abs=0.3)
    # over the surface: w − 1 mm between the passes inside, the slack at the outer gaps
    outer = ((arc - 32) - 4 * 31) / 2
    assert np.allclose(np.diff(s), [outer, 31, 31, 31, 31, outer], atol=0.3)


def test_a_noisy_scan_of_a_curved_panel_is_planned_for_the_true_surface():
    import open3d as o3d

    from ndi_studio.coverage import judge
    from ndi_studio.types import Plan

    true = panel(rectangle(200, 130, cx=350), height=cylinder_height(300.0, 60.0), h=1.0)
    rng = np.random.default_rng(11)
    v = np.asarray(true.vertices).copy()
    v[:, 2] += rng.normal(scale=0.1, size=len(v))          # scanner noise
    v[:, :2] += rng.normal(scale=0.1, size=(len(v), 2))
    tri = np.asarray(true.triangles)
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    u, c = np.unique(e, axis=0, return_counts=True)
    rim = np.unique(u[c == 1])
    v[rim, :2] += rng.normal(scale=0.3, size=(len(rim), 2))  # a jagged outline
    scan = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), true.triangles)
    seg = plan_segment(scan, PROBE, LAYOUT)
    d = seg.diagnostics
    assert d["corners"]["source"] == "detected" and len(d["corners"]["points"]) == 4   # noise fires no corner
    assert d["n_passes"] == 5 and len(seg.passes) == 5
    res = judge(true, Plan(PROBE, [seg]))
    assert res.coverage >= 0.95 and res.edge_coverage >= 0.9


def test_plain_lambda_steps_are_the_papers_convex_combination():
    m = panel(rectangle(200, 150, cx=350), height=cylinder_height(120.0, 60.0), h=2.0)
    surf = plan_segment(m, PROBE, LAYOUT)
    plain = plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headlands=False, surface_spacing=False)))
    ys_s = sorted(float(np.mean(p.points[:, 1])) for p in surf.passes)
    ys_p = sorted(float(np.mean(p.points[:, 1])) for p in plain.passes)
    assert ys_s[0] == pytest.approx(ys_p[0], abs=0.1) and ys_s[-1] == pytest.approx(ys_p[-1], abs=0.1)
    # plain λ steps are even in projection, so closer together over the steep sides
    assert np.allclose(np.diff(ys_p), np.diff(ys_p).mean(), atol=0.2)
    assert np.diff(ys_s)[0] < np.diff(ys_p)[0] - 0.5


def test_ellipse_falls_back_to_the_v1_extremes_and_still_covers_its_middle():
    m = panel(ellipse(150, 70, n=500, cx=350), h=2.0)
    seg = plan_segment(m, PROBE, LAYOUT)
    d = seg.diagnostics
    assert d["fallback"] and d["corners"]["source"] == "extremes"
    assert any("extremes" in w for w in d["warnings"])
    assert d["n_passes"] == math.ceil(140 / 32)
    assert all(len(p) >= 2 for p in seg.passes)


def test_narrow_strip_gets_one_middle_pass_and_a_hole_splits_passes():
    m = panel(rectangle(200, 32, cx=350), h=1.0)
    seg = plan_segment(m, PROBE, LAYOUT)
    assert seg.diagnostics["n_passes"] == 1 and len(seg.passes) == 1
    assert np.allclose(seg.passes[0].points[:, 1], 0.0, atol=0.05)
    # narrower than the probe: no footprint can hold the water column; said, not hidden
    thin = plan_segment(panel(rectangle(200, 28, cx=350), h=1.0), PROBE, LAYOUT)
    assert thin.passes == [] and thin.diagnostics["dropped_passes"] == [0]
    assert any("water column" in w for w in thin.diagnostics["warnings"])
    # a hole across the two middle passes' paths: they are split around it
    m2 = panel(rectangle(240, 100, cx=350), h=2.0)
    v, t = np.asarray(m2.vertices), np.asarray(m2.triangles)
    cen = v[t].mean(axis=1)
    keep = ~((np.abs(cen[:, 0] - 350) < 15) & (np.abs(cen[:, 1]) < 24))
    import open3d as o3d
    holed = o3d.geometry.TriangleMesh(m2.vertices, o3d.utility.Vector3iVector(t[keep].astype(np.int32)))
    seg2 = plan_segment(holed, PROBE, LAYOUT)
    assert seg2.diagnostics["split_passes"] and seg2.diagnostics["boundary"]["n_loops"] == 2
    sm = SurfaceModel(v, t[keep])
    for p in seg2.passes:
        assert column_holds(sm, p.points[[0, -1]], _frames(p)[[0, -1]], PROBE).holds.all()


def test_travel_directions_and_frames():
    pts = np.array([[0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 0]], float)
    x = travel_directions(pts)
    assert np.allclose(x[0], [1, 0, 0]) and np.allclose(x[-1], [1, 0, 0])
    assert np.allclose(x[1], np.array([1 + 1 / math.sqrt(2), 1 / math.sqrt(2), 0]) / np.linalg.norm(
        [1 + 1 / math.sqrt(2), 1 / math.sqrt(2), 0]))
    F = pose_frames(pts, np.tile([0, 0, 1.0], (4, 1)))
    assert np.allclose(F[:, :, 2], [0, 0, 1]) and np.allclose(np.cross(F[:, :, 2], F[:, :, 0]), F[:, :, 1])


def test_surface_query_hits_from_above_and_misses_outside():
    m = panel(rectangle(50, 50), height=lambda x, y: 0.1 * x + 5.0, h=2.0)
    sq = SurfaceQuery(np.asarray(m.vertices), np.asarray(m.triangles), np.array([0, 0, 1.0]))
    p, n, hit = sq.project(np.array([[0, 0, 100.0], [10, 5, -50.0], [60, 0, 0.0]]))
    assert hit.tolist() == [True, True, False]
    assert np.allclose(p[:2, 2], [5.0, 6.0], atol=1e-9)
    assert np.allclose(n[:2], np.array([-0.1, 0, 1]) / math.sqrt(1.01), atol=1e-9)


def test_reverse_pass_keeps_x_along_travel_and_z_unchanged():
    pts = np.column_stack([np.arange(5.0), np.zeros(5), np.zeros(5)])
    F = pose_frames(pts, np.tile([0, 0, 1.0], (5, 1)))
    from ndi_studio.geometry import matrix_to_quat
    p = Pass(pts, matrix_to_quat(F), np.ones(5, bool))
    r = reverse_pass(p)
    Fr = quat_to_matrix(r.quats)
    assert np.allclose(r.points[0], [4, 0, 0])
    assert np.allclose(Fr[:, :, 0], [-1, 0, 0]) and np.allclose(Fr[:, :, 2], [0, 0, 1])
    seq = boustrophedon([[p], [], [p]])
    assert len(seq) == 2 and seq[1].points[0, 0] == 4.0    # empty passes skipped, alternation kept


def test_segment_order_shortens_transit_and_is_deterministic():
    a = panel(rectangle(100, 60, cx=300), h=2.0)
    b = panel(rectangle(100, 60, cx=300, cy=200), h=2.0)
    c = panel(rectangle(100, 60, cx=300, cy=100), h=2.0)
    plan = plan_segments([a, b, c], PROBE)
    order = [s.id for s in plan.segments]
    assert order in ([0, 2, 1], [1, 2, 0])     # the middle segment is visited in the middle
    again = plan_segments([a, b, c], PROBE)
    assert dumps_plan(plan) == dumps_plan(again)   # byte-identical
    ends = [(s.passes[0].points[0], s.passes[-1].points[-1]) for s in plan.segments]
    hops = sum(np.linalg.norm(ends[k + 1][0] - ends[k][1]) for k in range(2))
    assert hops <= plan.extras["planner"]["transit_estimate_mm"] + 1e-6
    o, w, cost = order_segments([[[]] * 4])
    assert o == [0]


def test_bad_input_is_a_user_error():
    m = panel(rectangle(100, 60), h=2.0)
    with pytest.raises(NdiError):
        plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headlands=False, spacing=12.0)))          # d > b
    with pytest.raises(NdiError):
        plan_segment("not a mesh", PROBE)
    with pytest.raises(NdiError):
        plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headlands=False, bezier_orders=(1,))))
    with pytest.raises(NdiError):
        plan_segments([], PROBE)
    with pytest.raises(NdiError):
        plan_segments([m, m], PROBE, EdgeFitParams.from_dict(dict(headlands=False, corner_overrides=(3, 4))))


def test_operator_corner_overrides_change_the_primary_edges():
    m = panel(rectangle(200, 120, cx=350), h=2.0)
    # corners named as points: the plate is planned as if the short sides were the long ones
    pts = ((250.0, -60.0, 0.0), (450.0, -60.0, 0.0), (450.0, 60.0, 0.0), (250.0, 60.0, 0.0))
    seg = plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headlands=False, corner_overrides=pts)))
    d = seg.diagnostics
    assert d["corners"]["source"] == "override"
    assert d["edges"]["E1"]["length_mm"] == pytest.approx(200, abs=1.0)
    got = np.array(d["corners"]["points"])
    assert np.allclose(np.sort(got[:, 0]), [250, 250, 450, 450], atol=1.0)


def _taper_passes(mode: str):
    from tests.helpers.refine_kit import trapezoid

    m = trapezoid(length=200.0, wide=160.0, narrow=60.0, h=1.5)
    return plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headlands=False, spacing_mode=mode))).passes


def _gaps_at(passes, x: float) -> np.ndarray:
    """Sorted y of every pass crossing the station x, and their differences."""
    ys = []
    for p in passes:
        xs = p.points[:, 0]
        if xs.min() <= x <= xs.max():
            o = np.argsort(xs)
            ys.append(float(np.interp(x, xs[o], p.points[o, 1])))
    return np.diff(np.sort(ys))


@pytest.mark.parametrize("mode", ["middle", "offset"])
def test_on_a_taper_the_passes_keep_their_spacing_where_fraction_steps_crowd(mode):
    kept, crowd = _taper_passes(mode), _taper_passes("fraction")
    narrow = 170.0                              # near the narrow end (60 mm wide at x = 200)
    g_kept, g_crowd = _gaps_at(kept, narrow), _gaps_at(crowd, narrow)
    # fraction steps: every pass still crosses the narrow end, crowded together
    assert len(g_crowd) == len(crowd) - 1 and g_crowd.max() < 15.0
    # kept spacing: the passes between the edge passes stay about as far apart as at
    # the wide end (the outer ones run out over the edge passes instead)
    wide_gaps = _gaps_at(kept, 30.0)
    inner = g_kept[g_kept > 3.0]           # (passes running out lie on the edge pass)
    assert inner.size >= 2 and inner.size < len(g_crowd)
    assert np.median(inner) > 1.5 * np.median(g_crowd) and inner.max() <= np.max(wide_gaps) + 1.0
    assert np.median(wide_gaps) == pytest.approx(np.median(_gaps_at(crowd, 30.0)), rel=0.25)


def test_unknown_spacing_mode_is_a_user_error():
    m = panel(rectangle(200, 150, cx=350), h=3.0)
    with pytest.raises(NdiError, match="spacing_mode"):
        plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headlands=False, spacing_mode="zigzag")))


def test_pass_overlap_none_splits_the_widest_station_evenly():
    m = panel(rectangle(240, 200, cx=350), h=2.0)
    seg = plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headlands=False, pass_overlap_mm=None)))
    ys = [float(np.mean(p.points[:, 1])) for p in seg.passes]
    assert np.allclose(np.diff(ys), (200 - 32) / 6, atol=0.05)          # evenly spaced
    with pytest.raises(NdiError, match="pass_overlap_mm"):
        plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headlands=False, pass_overlap_mm=20.0)))


def test_edges_mode_keeps_each_half_parallel_to_its_own_edge_pass():
    from scipy.spatial import cKDTree

    passes = sorted(_taper_passes("edges"), key=lambda p: float(np.mean(p.points[:, 1])))
    t = np.linspace(0.0, 1.0, 50)[:, None]
    for edge in (passes[0], passes[-1]):
        # the edge pass as a dense polyline; its neighbour stays w − 1 mm from it
        dense = cKDTree(np.concatenate([a + t * (b - a) for a, b in zip(edge.points[:-1], edge.points[1:])]))
        lo, hi = edge.points[:, 0].min() + 20, edge.points[:, 0].max() - 20
        dists = []
        for p in passes:
            inside = (p.points[:, 0] > lo) & (p.points[:, 0] < hi)
            if p is not edge and inside.sum() >= 3:
                dists.append(dense.query(p.points[inside])[0])
        parallel = sorted(float(np.median(x)) for x in dists if np.ptp(x) < 1.5)
        # its own half runs parallel to it, w − 1 mm apart (the 2nd twice as far)
        assert parallel[0] == pytest.approx(31.0, abs=1.5)
        assert len(parallel) < len(dists)          # the other half crosses it


def test_auto_spacing_mode_follows_converging_edges_only():
    from ndi_studio.edgefit.passes import resolve_spacing_mode

    assert resolve_spacing_mode("auto", np.full(50, 150.0), 32.0) == "middle"
    assert resolve_spacing_mode("auto", np.linspace(160.0, 40.0, 50), 32.0) == "edges"
    # a narrowing only at the very ends (rounded corners) is not a taper
    w = np.full(50, 150.0)
    w[:3] = w[-3:] = 60.0
    assert resolve_spacing_mode("auto", w, 32.0) == "middle"
    assert resolve_spacing_mode("fraction", np.linspace(160.0, 40.0, 50), 32.0) == "fraction"


def test_edge_overhang_moves_the_edge_passes_towards_the_edges():
    m = panel(rectangle(240, 200, cx=350), h=2.0)
    seg = plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(headlands=False, edge_overhang_mm=0.5)))
    ys = sorted(float(np.mean(p.points[:, 1])) for p in seg.passes)
    assert ys[0] == pytest.approx(-100 + 15.5, abs=0.05) and ys[-1] == pytest.approx(100 - 15.5, abs=0.05)
    with pytest.raises(NdiError, match="edge_overhang_mm"):
        plan_segment(m, PROBE, EdgeFitParams.from_dict(dict(edge_overhang_mm=2.0)))
