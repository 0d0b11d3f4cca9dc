"""Tests of the coverage judge (ndi_studio.coverage) with answers worked out by hand.

Test surfaces are built here with numpy (no dependency on ndi_studio.samples):
``plate(nx, ny)`` is an nx × ny mm plate at z = 0 triangulated on a 1 mm grid, two
triangles per cell, so triangle centroids sit at (i + 1/3, j + 2/3) and
(i + 2/3, j + 1/3) and every triangle has area 0.5 mm². Box bounds in the tests are
placed on whole millimetres, so whole cells fall in or out of the footprint and the
hand-computed areas are exact (a cell counts when i ≥ lo and i + 1 ≤ hi).

The default probe: w = 32 mm (across the pass), b = 10 mm (along the pass).
Derivation used throughout: a straight run from s0 to s1 at 1 mm sweep spacing,
footprint fully on the part, inspects the strip [s0 − b/2, s1 + b/2] × [y − w/2,
y + w/2], i.e. (L + b) × w, because successive footprints (10 mm long, 1 mm apart)
overlap and the run's final point is a sweep position too.
"""

from __future__ import annotations

import json
import math

import numpy as np
import open3d as o3d
import pytest

from ndi_studio.cli import main
from ndi_studio.config import SpeedConfig
from ndi_studio.coverage import (ModelConstants, SurfaceModel, footprint_grid, judge, judge_pass, pass_inspected,
                                 point_holds, summarize, sweep_positions)
from ndi_studio.errors import NdiError
from ndi_studio.geometry import frames_from_x_z, matrix_to_quat, quat_to_matrix
from ndi_studio.meshio import write_triangle_mesh
from ndi_studio.planio import write_plan
from ndi_studio.types import Pass, Plan, ProbeSpec, SegmentPlan

W, B = 32.0, 10.0
PROBE = ProbeSpec(W, B, 10.0)


# ---------------------------------------------------------------- test geometry
def grid_mesh(xs, ys, z_of=None, hole=None) -> o3d.geometry.TriangleMesh:
    """Triangulated height field over the grid xs × ys (1-D arrays), z = z_of(X, Y).

    hole = (i0, i1, j0, j1) removes the cells i0 ≤ i < i1, j0 ≤ j < j1.
    """
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    Z = np.zeros_like(X) if z_of is None else z_of(X, Y)
    V = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    nx, ny = len(xs) - 1, len(ys) - 1
    I, J = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij"))
    if hole is not None:
        i0, i1, j0, j1 = hole
        keep = ~((I >= i0) & (I < i1) & (J >= j0) & (J < j1))
        I, J = I[keep], J[keep]
    k = lambda i, j: i * (ny + 1) + j  # noqa: E731
    T = np.concatenate([np.stack([k(I, J), k(I + 1, J), k(I + 1, J + 1)], axis=1),
                        np.stack([k(I, J), k(I + 1, J + 1), k(I, J + 1)], axis=1)])
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(T.astype(np.int32)))


def plate(nx=120, ny=80, **kw):
    return grid_mesh(np.arange(nx + 1.0), np.arange(ny + 1.0), **kw)


def frame_quat(x, z):
    return matrix_to_quat(frames_from_x_z(np.asarray(x, float), np.asarray(z, float)))


def line_pass(x0, x1, y, spacing=5.0, z_axis=(0.0, 0.0, 1.0), scan=None, height=0.0) -> Pass:
    """Straight pass along world x from x0 to x1 at world y, points every `spacing` mm."""
    n = int(round(abs(x1 - x0) / spacing)) + 1
    x = np.linspace(x0, x1, n)
    pts = np.stack([x, np.full(n, y), np.full(n, height)], axis=1)
    q = frame_quat([math.copysign(1.0, x1 - x0), 0, 0], z_axis)
    s = np.ones(n, bool) if scan is None else np.asarray(scan, bool)
    return Pass(pts, np.tile(q, (n, 1)), s)


def plan_of(*passes, segments=None) -> Plan:
    if segments is None:
        return Plan(PROBE, [SegmentPlan(0, list(passes))])
    return Plan(PROBE, [SegmentPlan(i, list(s)) for i, s in enumerate(segments)])


@pytest.fixture(scope="module")
def plate_sm():
    return SurfaceModel.from_mesh(plate())


A_PLATE = 120.0 * 80.0


# ---------------------------------------------------------------- building blocks
def test_footprint_grid_counts_include_both_ends():
    g = footprint_grid(PROBE)
    assert g.shape == (33 * 11, 2)
    assert g[:, 0].min() == -5 and g[:, 0].max() == 5 and g[:, 1].min() == -16 and g[:, 1].max() == 16
    g2 = footprint_grid(ProbeSpec(31.5, 9.2, 10))  # non-integer: ceil-based counts, ends kept
    assert g2.shape == (33 * 11, 2)
    assert np.isclose(g2[:, 1].max(), 15.75) and np.isclose(g2[:, 0].min(), -4.6)


def test_sweep_positions_every_mm_last_step_shorter_plus_final_point():
    # moves of 2.5 mm and 3 mm: s = 0, 1, 2 | 2.5, 3.5, 4.5 | final point 5.5
    q0 = frame_quat([1, 0, 0], [0, 0, 1])
    pts = np.array([[0, 0, 0], [2.5, 0, 0], [5.5, 0, 0.0]])
    sw = sweep_positions(Pass(pts, np.tile(q0, (3, 1)), [True, True, True]))
    assert np.allclose(sw.points[:, 0], [0, 1, 2, 2.5, 3.5, 4.5, 5.5])
    assert sw.scan_length_mm == pytest.approx(5.5) and sw.transit_length_mm == 0
    # orientation slerped: halfway along a move that turns the pose 90° about z → 45°
    q1 = frame_quat([0, 1, 0], [0, 0, 1])
    p = Pass([[0, 0, 0], [4, 0, 0]], [q0, q1], [True, True])
    sw = sweep_positions(p)
    assert len(sw) == 5
    x_axis = sw.rotations[2][:, 0]
    assert np.allclose(x_axis, [math.cos(math.pi / 4), math.sin(math.pi / 4), 0], atol=1e-9)
    # a lone scan point between skip points has no inspecting move: no positions
    p = Pass([[0, 0, 0], [5, 0, 0], [10, 0, 0]], np.tile(q0, (3, 1)), [False, True, False])
    assert len(sweep_positions(p)) == 0


# ---------------------------------------------------------------- one pass on a plate
def test_single_pass_along_the_middle(plate_sm):
    # L = 80 mm (x 20 → 100 at y 40): inspected (L + b) × w = 90 × 32 = 2880 mm²
    r = judge(plate_sm, plan_of(line_pass(20, 100, 40)))
    assert r.coverage == pytest.approx(90 * 32 / A_PLATE, rel=1e-9)
    assert r.inspected_area_mm2 == pytest.approx(2880.0)
    assert r.scan_length_mm == pytest.approx(80.0) and r.transit_length_mm == 0.0
    assert r.efficiency == pytest.approx(2880 / (32 * 80))
    assert r.sweep_positions == 81 and r.holding_positions == 81  # 0..79 mm + the final point
    assert r.redundant == 0.0 and r.passes == 1 and r.tri_pass_count.max() == 1
    assert r.lower_bound_scan_length_mm == pytest.approx(A_PLATE / 32)
    assert r.scan_length_over_bound == pytest.approx(80 / 300)
    c = r.tri_centroid[r.tri_pass_count > 0]
    assert c[:, 0].min() > 15 and c[:, 0].max() < 105 and c[:, 1].min() > 24 and c[:, 1].max() < 56


def test_pass_running_over_the_plate_end(plate_sm):
    # x 60.25 → 140.25 on a 120 mm plate. A footprint column (33 rays) off the part is
    # already more than 5 % of 363 rays, so the column holds only while x + b/2 ≤ 120:
    # positions 60.25 … 114.25 (55 of them). Inspected x ∈ [55.25, 119.25] → cells
    # 55 … 118 → 64 × 32 = 2048 mm². The scan length is still the whole 80 mm.
    r = judge(plate_sm, plan_of(line_pass(60.25, 140.25, 40)))
    assert r.holding_positions == 55 and r.sweep_positions == 81
    assert r.inspected_area_mm2 == pytest.approx(64 * 32)
    assert r.scan_length_mm == pytest.approx(80.0)
    assert r.efficiency == pytest.approx(2048 / (32 * 80))
    held = r.sweep_points[r.sweep_holds]
    assert held[:, 0].max() == pytest.approx(114.25)


def test_pass_half_over_the_side_edge_inspects_nothing(plate_sm):
    # at y = 72.5 the footprint spans y 56.5 … 88.5: 9 of 33 columns off the plate
    r = judge(plate_sm, plan_of(line_pass(20, 100, 72.5)))
    assert r.holding_positions == 0 and r.coverage == 0.0 and r.scan_length_mm == pytest.approx(80)
    assert np.allclose(r.sweep_fraction, 24 / 33)


def test_column_hold_threshold_is_95_percent_of_the_grid(plate_sm):
    # pass along world y near the edge x = 120: the pose's y axis is world −x, so the 33
    # footprint columns across the pass lie at world x = px − 16 … px + 16, 11 rays each.
    q = frame_quat([0, 1, 0], [0, 0, 1])
    pts = np.array([[103.5, 40, 0], [104.5, 40, 0], [105.5, 40, 0]])
    h = point_holds(plate_sm, Pass(pts, np.tile(q, (3, 1)), [True] * 3), PROBE)
    # 0 columns off: 363/363; 1 off: 352/363 = 97.0 % holds; 2 off: 341/363 = 93.9 % fails
    assert np.allclose(h.fraction, [1.0, 352 / 363, 341 / 363])
    assert h.holds.tolist() == [True, True, False]
    assert h.rays == 3 * 363


def test_probe_tilted_10_degrees_inspects_nothing(plate_sm):
    # roll 10° about the travel axis: the footprint still finds the plate within ±4 mm
    # (±16 · sin 10° = ±2.8 mm) but the axis is 10° > 5° off the normal → no column.
    tilt = lambda deg: (0.0, -math.sin(math.radians(deg)), math.cos(math.radians(deg)))  # noqa: E731
    r = judge(plate_sm, plan_of(line_pass(20, 100, 40, z_axis=tilt(10))))
    assert r.holding_positions == 0 and r.coverage == 0.0
    assert np.allclose(r.sweep_fraction, 1.0)
    assert np.allclose(r.sweep_axis_angle_deg, 10.0)
    assert r.scan_length_mm == pytest.approx(80) and r.efficiency == 0.0
    # control: 4° holds and inspects (the inspected box is tilted 4°, so ≈ (L + b) × w)
    r4 = judge(plate_sm, plan_of(line_pass(20, 100, 40, z_axis=tilt(4))))
    assert r4.holding_positions == 81
    assert r4.inspected_area_mm2 == pytest.approx(90 * 32 * math.cos(math.radians(4)), rel=0.04)


@pytest.mark.parametrize("fold_deg, bent_inspected", [(25.0, False), (15.0, True)])
def test_inspected_triangles_need_normal_within_20_degrees(fold_deg, bent_inspected):
    # plate folded up by fold_deg along y = 40; pass along x at y = 28 → the footprint
    # reaches y = 44: 4 mm of the bent part, at most 4·tan 25° = 1.9 mm above the plane.
    # Column holds (axis ⟂ flat part). Bent triangles are inside the box, so they are
    # inspected only if their normal is within 20° of the axis.
    t = math.tan(math.radians(fold_deg))
    sm = SurfaceModel.from_mesh(plate(z_of=lambda X, Y: np.where(Y > 40, (Y - 40) * t, 0.0)))
    r = judge(sm, plan_of(line_pass(20, 100, 28)))
    assert r.holding_positions == 81
    ins = r.tri_pass_count > 0
    bent = r.tri_centroid[:, 1] > 40
    flat_area = 90 * 28  # x cells 15..104, y rows 12..39
    assert r.tri_area[ins & ~bent].sum() == pytest.approx(flat_area)
    if bent_inspected:  # rows 40..43 (centroid y ≤ 44), each cell of area 1 / cos(fold)
        assert r.tri_area[ins & bent].sum() == pytest.approx(90 * 4 / math.cos(math.radians(fold_deg)))
    else:
        assert not (ins & bent).any()


@pytest.mark.parametrize("radius", [40.0, 100.0])
def test_curved_surface_cylinder(radius):
    # cylinder of radius R about the x axis, pass along its crest x 15 → 45 (L = 30).
    # Inspected arc half-angle θ = min(20° normal limit, asin(w/2 / R) box limit):
    # R = 40: 20° (asin 0.4 = 23.6°); R = 100: asin 0.16 = 9.2°. The |z| ≤ 4 mm bound
    # is not reached (R(1 − cos θ) = 2.4 / 1.3 mm) and the column holds (sagitta at
    # y = 16 is 3.3 / 1.3 mm < 4). Area = (L + b) · 2Rθ. The angular grid is chosen with
    # θ on a grid line so the centroid discretisation does not blur the strip's edge.
    theta = min(math.radians(20), math.asin(16 / radius))
    k = int(round(radius * theta / 0.25))
    ang = np.arange(-2 * k, 2 * k + 1) * (theta / k)
    xs = np.arange(61.0)
    X, A = np.meshgrid(xs, ang, indexing="ij")
    m = grid_mesh(xs, ang, z_of=lambda X, Y: radius * np.cos(Y))
    v = np.asarray(m.vertices)
    v[:, 1] = radius * np.sin(v[:, 1])  # the grid's second coordinate was the angle
    m.vertices = o3d.utility.Vector3dVector(v)
    sm = SurfaceModel.from_mesh(m)
    r = judge(sm, plan_of(line_pass(15, 45, 0.0, height=radius)))
    assert r.holding_positions == r.sweep_positions == 31
    assert r.inspected_area_mm2 == pytest.approx(40 * 2 * radius * theta, rel=2e-3)


# ---------------------------------------------------------------- several passes
def test_two_overlapping_passes_redundant_and_time(plate_sm):
    # A at y 30 (strip y 14..46), B back at y 50 (y 34..66), both x 20 ↔ 100.
    # union y 14..66: 52 × 90 = 4680; overlap y 34..46: 12 × 90 = 1080 mm².
    # transit: (100, 30) → (100, 50) = 20 mm. time = 160/50 + 20/250 + 2 × 2 = 7.28 s.
    a, b = line_pass(20, 100, 30), line_pass(100, 20, 50)
    for plan in (plan_of(a, b), plan_of(segments=[[a], [b]])):  # across segments too
        r = judge(plate_sm, plan)
        assert r.coverage == pytest.approx(4680 / A_PLATE)
        assert r.redundant == pytest.approx(1080 / A_PLATE)
        assert r.tri_pass_count.max() == 2
        assert r.scan_length_mm == pytest.approx(160) and r.transit_length_mm == pytest.approx(20)
        assert r.passes == 2
        assert r.inspection_time_s == pytest.approx(7.28)
    r = judge(plate_sm, plan_of(a, b), SpeedConfig(scan=20.0, transit=100.0, pass_start_s=5.0))
    assert r.inspection_time_s == pytest.approx(160 / 20 + 20 / 100 + 2 * 5.0)


def test_one_pass_over_itself_is_not_redundant(plate_sm):
    # out 20 → 100 and back at y 40 within one pass. The pose keeps its orientation on
    # the way back (the model does not require x = travel direction); turning it would
    # slerp the footprint through 90° at the turn and widen the strip there.
    fwd, back = line_pass(20, 100, 40), line_pass(100, 20, 40)
    p = Pass(np.concatenate([fwd.points, back.points[1:]]), np.concatenate([fwd.quats, fwd.quats[1:]]),
             np.ones(2 * len(fwd) - 1, bool))
    r = judge(plate_sm, plan_of(p))
    assert r.redundant == 0.0 and r.tri_pass_count.max() == 1
    assert r.coverage == pytest.approx(2880 / A_PLATE) and r.scan_length_mm == pytest.approx(160)


def test_skip_point_moves_inspect_nothing(plate_sm):
    # points x = 20, 30, … 100; x = 60 has scan false, so moves 50→60 and 60→70 are
    # transit. Runs 20→50 and 70→100 inspect [15, 55] and [65, 105]: 80 × 32 = 2560.
    scan = np.ones(9, bool)
    scan[4] = False
    r = judge(plate_sm, plan_of(line_pass(20, 100, 40, spacing=10, scan=scan)))
    assert r.inspected_area_mm2 == pytest.approx(2560)
    assert r.scan_length_mm == pytest.approx(60) and r.transit_length_mm == pytest.approx(20)
    assert r.sweep_positions == 2 * 31
    x = r.sweep_points[:, 0]
    assert not ((x > 50) & (x < 70)).any()
    assert r.inspection_time_s == pytest.approx(60 / 50 + 20 / 250 + 2.0)
    c = r.tri_centroid[r.tri_pass_count > 0]
    assert not ((c[:, 0] > 55) & (c[:, 0] < 65)).any()


# ---------------------------------------------------------------- edge band
def test_edge_band_and_edge_coverage_on_a_plate(plate_sm):
    # band: centroids within 16 mm of the rim. Interior cells x 16..103, y 16..63 →
    # 88 × 48 = 4224 mm²; band = 9600 − 4224 = 5376 mm².
    band = plate_sm.edge_band(16.0)
    assert plate_sm.areas[band].sum() == pytest.approx(5376)
    assert len(plate_sm.boundary_edges) == 2 * (120 + 80)
    # pass along the lower rim at y 17 (strip y 1..33, x 15..105): 2880 mm² inspected,
    # of which interior x 16..103 × y 16..32 = 88 × 17 = 1496 → band part 1384 mm².
    r = judge(plate_sm, plan_of(line_pass(20, 100, 17)))
    assert r.coverage == pytest.approx(2880 / A_PLATE)
    assert r.edge_area_mm2 == pytest.approx(5376)
    assert r.edge_coverage == pytest.approx(1384 / 5376)


def test_edge_band_uses_true_distance_to_outer_rim_and_hole():
    # 20 × 20 mm hole (cells x 50..69, y 30..49). Distance to the outer rim is
    # min(x, 120 − x, y, 80 − y); to the hole rim hypot of the per-axis gaps (rounded
    # corners), so a centroid diagonally off a hole corner by ~15 mm in x and y is out.
    sm = SurfaceModel.from_mesh(plate(hole=(50, 70, 30, 50)))
    assert len(sm.boundary_edges) == 400 + 80
    x, y = sm.centroids[:, 0], sm.centroids[:, 1]
    d_out = np.minimum.reduce([x, 120 - x, y, 80 - y])
    d_hole = np.hypot(np.maximum.reduce([50 - x, 0 * x, x - 70]), np.maximum.reduce([30 - y, 0 * y, y - 50]))
    expect = np.minimum(d_out, d_hole) <= 16
    band = sm.edge_band(16.0)
    assert np.array_equal(band, expect)
    corner = np.argmin(np.hypot(x - (70 + 12.33), y - (50 + 12.33)))  # 17.4 mm from the corner
    assert not band[corner]
    side = np.argmin(np.hypot(x - (70 + 12.33), y - 40.33))  # 12.3 mm from the hole's side
    assert band[side]


def test_duplicated_vertices_are_merged_for_boundary_edges(plate_sm):
    m = plate()
    v, t = np.asarray(m.vertices), np.asarray(m.triangles)
    soup = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v[t].reshape(-1, 3)),
                                     o3d.utility.Vector3iVector(np.arange(3 * len(t)).reshape(-1, 3).astype(np.int32)))
    sm = SurfaceModel.from_mesh(soup)  # an STL-like triangle soup
    assert len(sm.boundary_edges) == 400
    assert np.array_equal(sm.edge_band(16.0), plate_sm.edge_band(16.0))


# ---------------------------------------------------------------- API for refinement
def test_per_pass_api_matches_judge_and_frames_do_not_matter(plate_sm):
    a, b = line_pass(20, 100, 30), line_pass(100, 20, 50)
    plan = plan_of(a, b)
    per = [judge_pass(plate_sm, p, PROBE) for p in plan.passes()]
    # move pass b by 4 mm and recompute only that pass
    b2 = Pass(b.points + [0, 4, 0], b.quats, b.scan)
    per[1] = judge_pass(plate_sm, b2, PROBE)
    plan2 = plan_of(a, b2)
    r_inc, r_full = summarize(plate_sm, plan2, per), judge(plate_sm, plan2)
    assert r_inc.to_dict() == r_full.to_dict()
    assert np.array_equal(r_inc.tri_pass_count, r_full.tri_pass_count)
    assert np.array_equal(pass_inspected(plate_sm, a, PROBE), r_full.per_pass[0].inspected)
    assert r_full.redundant == pytest.approx(8 * 90 / A_PLATE)  # overlap y 38..46
    # a mesh gives the same as its SurfaceModel; repeated runs are identical
    assert judge(plate(), plan2).to_dict() == r_full.to_dict()
    # rigid motion of surface and plan together changes nothing
    rot = quat_to_matrix(np.array([0.8, 0.2, -0.4, 0.4]))
    off = np.array([420.0, -130.0, 260.0])
    m = plate()
    m.vertices = o3d.utility.Vector3dVector(np.asarray(m.vertices) @ rot.T + off)
    moved = [Pass(p.points @ rot.T + off, matrix_to_quat(rot @ p.rotations()), p.scan) for p in plan2.passes()]
    r_rot = judge(m, plan_of(*moved))
    for k, v in r_full.to_dict().items():
        assert r_rot.to_dict()[k] == pytest.approx(v, abs=1e-5), k


def test_triangle_winding_does_not_matter_by_default(plate_sm):
    m = plate()
    m.triangles = o3d.utility.Vector3iVector(np.asarray(m.triangles)[:, ::-1].copy())  # normals −z
    flipped = SurfaceModel.from_mesh(m)
    plan = plan_of(line_pass(20, 100, 40))
    assert judge(flipped, plan).to_dict() == judge(plate_sm, plan).to_dict()
    strict = judge(flipped, plan, constants=ModelConstants(two_sided=False))
    assert strict.holding_positions == 0 and strict.coverage == 0.0


def test_empty_plan_and_single_point_pass(plate_sm):
    r = judge(plate_sm, Plan(PROBE, []))
    assert (r.coverage, r.scan_length_mm, r.transit_length_mm, r.passes, r.inspection_time_s) == (0, 0, 0, 0, 0)
    assert r.edge_coverage == 0.0 and r.efficiency == 0.0 and r.sweep_points.shape == (0, 3)
    one = line_pass(50, 50, 40)  # a single point: no move, nothing inspected, one pass start
    r = judge(plate_sm, plan_of(one, line_pass(60, 60, 40)))
    assert r.coverage == 0 and r.transit_length_mm == pytest.approx(10) and r.passes == 2
    assert r.inspection_time_s == pytest.approx(10 / 250 + 2 * 2.0)


def test_constants_are_the_models():
    c = ModelConstants()
    assert (c.sample_step_mm, c.grid_step_mm, c.hold_fraction, c.column_tol_mm, c.ray_start_mm,
            c.hold_angle_deg, c.inspect_angle_deg, c.box_half_height_mm) == (1, 1, 0.95, 4, 30, 5, 20, 4)


def test_degenerate_surface_is_a_user_error():
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]])),
                                  o3d.utility.Vector3iVector(np.array([[0, 1, 2]], np.int32)))
    with pytest.raises(NdiError, match="non-zero area"):
        SurfaceModel.from_mesh(m)


# ---------------------------------------------------------------- CLI and picture
@pytest.fixture
def files(tmp_path):
    mesh = tmp_path / "plate.ply"
    write_triangle_mesh(plate(), mesh)
    plan = tmp_path / "plan.json"
    write_plan(plan_of(line_pass(20, 100, 30), line_pass(100, 20, 50)), plan)
    return tmp_path, mesh, plan


def test_cli_prints_one_json_line_and_draws_png(files, capfd):
    tmp, mesh, plan = files
    png = tmp / "map.png"
    assert main(["evaluate", str(mesh), str(plan), "--png", str(png)]) == 0
    out = capfd.readouterr().out
    assert out.count("\n") == 1 and out.endswith("\n")
    d = json.loads(out)
    for key in ("coverage", "edge_coverage", "redundant", "scan_length_mm", "transit_length_mm",
                "efficiency", "inspection_time_s", "passes"):
        assert key in d
    assert d["coverage"] == pytest.approx(4680 / A_PLATE, abs=1e-6)
    assert d["redundant"] == pytest.approx(1080 / A_PLATE, abs=1e-6)
    assert d["passes"] == 2 and d["inspection_time_s"] == pytest.approx(7.28)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp.iterdir()) == ["map.png", "plan.json", "plate.ply"]  # no temp files
    # a cell file changes the speeds; output is deterministic
    cell = tmp / "cell.toml"
    cell.write_text("[speeds]\nscan = 20.0\ntransit = 100.0\npass_start_s = 5.0\n")
    assert main(["evaluate", str(mesh), str(plan), "--cell", str(cell)]) == 0
    out1 = capfd.readouterr().out
    assert json.loads(out1)["inspection_time_s"] == pytest.approx(18.2)
    assert main(["evaluate", str(mesh), str(plan), "--cell", str(cell)]) == 0
    assert capfd.readouterr().out == out1


def _bad_cases(tmp, mesh, plan):
    pc = tmp / "cloud.ply"
    o3d.io.write_point_cloud(str(pc), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.random.default_rng(0).random((50, 3)))))
    flat = tmp / "flat.ply"
    write_triangle_mesh(o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]])),
                                                  o3d.utility.Vector3iVector(np.array([[0, 1, 2]], np.int32))), flat)
    broken = tmp / "broken.json"
    broken.write_text('{"schema": "ndi-studio/plan@1", "segments": [')
    noquats = tmp / "noquats.json"
    doc = json.loads(plan.read_text())
    del doc["segments"][0]["passes"][0]["quats"]
    noquats.write_text(json.dumps(doc))
    badcell = tmp / "bad.toml"
    badcell.write_text("[speeds]\nwarp = 9\n")
    return [
        ([str(tmp / "missing.ply"), str(plan)], "does not exist"),
        ([str(mesh), str(tmp / "missing.json")], "does not exist"),
        ([str(pc), str(plan)], "no triangles"),
        ([str(flat), str(plan)], "non-zero area"),
        ([str(mesh), str(broken)], "not valid JSON"),
        ([str(mesh), str(noquats)], "quats"),
        ([str(mesh), str(plan), "--cell", str(badcell)], "warp"),
    ]


def test_cli_bad_inputs_exit_2_with_a_message(files, capfd):
    tmp, mesh, plan = files
    for argv, msg in _bad_cases(tmp, mesh, plan):
        assert main(["evaluate", *argv]) == 2, argv
        cap = capfd.readouterr()
        assert cap.out == "" and msg in cap.err, (argv, cap.err)
        assert "Traceback" not in cap.err


def test_scan_map_colours_matplotlib(plate_sm, tmp_path):
    from matplotlib.image import imread

    from ndi_studio.scanmap_render import BLUE, GREEN, ORANGE, RED, render_scan_map

    scan = np.ones(17, bool)
    scan[8] = False
    plan = plan_of(line_pass(20, 100, 30, scan=scan), line_pass(100, 20, 50))
    r = judge(plate_sm, plan)
    png = tmp_path / "m.png"
    assert render_scan_map(plate_sm, r, plan, png, renderer="matplotlib") == "matplotlib"
    img = imread(png)[:, :, :3]
    for colour in (GREEN, BLUE, RED, ORANGE):
        assert (np.abs(img - np.array(colour)).max(axis=2) < 0.02).sum() > 20, colour
    # deterministic picture
    png2 = tmp_path / "m2.png"
    render_scan_map(plate_sm, r, plan, png2, renderer="matplotlib")
    assert png.read_bytes() == png2.read_bytes()
    with pytest.raises(NdiError):
        render_scan_map(plate_sm, r, plan, png, renderer="povray")


def test_open3d_picture_agrees_with_matplotlib(plate_sm, tmp_path):
    from matplotlib.image import imread

    from ndi_studio.scanmap_render import render_scan_map

    plan = plan_of(line_pass(20, 100, 30), line_pass(100, 20, 50))
    r = judge(plate_sm, plan)
    try:
        used = render_scan_map(plate_sm, r, plan, tmp_path / "o3d.png", renderer="open3d")
    except NdiError as e:  # no usable Open3D offscreen rendering on this machine
        pytest.fail(f"Open3D offscreen rendering failed ({e}); `make setup` installs the Mesa drivers it needs")
    assert used == "open3d"
    render_scan_map(plate_sm, r, plan, tmp_path / "mpl.png", renderer="matplotlib")
    a, b = imread(tmp_path / "o3d.png")[:, :, :3], imread(tmp_path / "mpl.png")[:, :, :3]
    assert a.shape == b.shape
    assert (np.abs(a - b).max(axis=2) < 0.05).mean() > 0.95  # same picture up to edges and lines


def test_open3d_draws_triangles_wound_either_way_and_reuses_its_renderer(tmp_path):
    """Each triangle is drawn once, whichever way it is wound (the render child winds it
    to face the viewer; Open3D 0.19's unlit material culls nothing either way): a plate
    whose every other triangle is wound away is drawn whole, the same picture as the
    consistently wound plate; three scenes in one child (one renderer reused) give the
    pixels each gives alone."""
    from matplotlib.image import imread

    from ndi_studio.scanmap_render import BLUE, GREEN, RED, Picture, Scene, View, render_pictures

    m = plate(40, 30)
    V, T = np.asarray(m.vertices), np.asarray(m.triangles)
    mixed = T.copy()
    mixed[::2] = mixed[::2, ::-1]
    rng = np.random.default_rng(0)
    colors = rng.choice(np.array([GREEN, BLUE, RED]), size=len(T))
    view = View(np.array([20.0, 15.0, 0.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]),
                22.0, 16.5)
    none = np.zeros((0, 2, 3)), np.zeros((0, 3)), np.zeros((0, 3))
    got = {}

    def picture(name, tris):
        def compose(image):
            assert image is not None, "Open3D did not render"
            got[name] = image
        return Picture(Scene(V, tris, colors, *none, view, 400, 300), compose)

    assert render_pictures([picture("consistent", T), picture("mixed", mixed), picture("again", T)],
                           renderer="open3d") == "open3d"
    assert render_pictures([picture("alone", mixed)], renderer="open3d") == "open3d"
    np.testing.assert_array_equal(got["consistent"], got["mixed"])
    np.testing.assert_array_equal(got["mixed"], got["alone"])
    np.testing.assert_array_equal(got["consistent"], got["again"])
    img = got["mixed"].astype(float) / 255.0
    white = (np.abs(img - 1.0).max(axis=2) < 0.02).mean()
    assert abs(white - (1.0 - (40 * 30) / (44 * 33))) < 0.02     # the plate's share of the view: none culled
    for colour in (GREEN, BLUE, RED):
        assert (np.abs(img - np.array(colour)).max(axis=2) < 0.02).mean() > 0.2, colour


def test_a_warm_render_child_serves_several_batches(tmp_path):
    """The job's render child renders batch after batch (the plan's pictures, then the
    scan map), the pixels a fresh child gives; once it has ended (closed, or killed),
    a fresh child takes over."""
    from ndi_studio.render_child import render_open3d, start_render_child
    from ndi_studio.scanmap_render import BLUE, GREEN, RED, Scene, View

    m = plate(30, 20)
    V, T = np.asarray(m.vertices), np.asarray(m.triangles)
    colors = np.random.default_rng(1).choice(np.array([GREEN, BLUE, RED]), size=len(T))
    view = View(np.array([15.0, 10.0, 0.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]),
                16.0, 11.0)
    none = np.zeros((0, 2, 3)), np.zeros((0, 3)), np.zeros((0, 3))
    scenes = [Scene(V, T, colors, *none, view, 320, 220), Scene(V, T, colors[::-1].copy(), *none, view, 320, 220)]
    fresh, why = render_open3d(scenes)
    assert fresh is not None, why
    child = start_render_child()
    assert child is not None
    try:
        for batch in ([scenes[0]], [scenes[1]], scenes):
            got, why = render_open3d(batch, child)
            assert got is not None, why
            assert child.alive()
            want = fresh if len(batch) == 2 else [fresh[0 if batch[0] is scenes[0] else 1]]
            for a, b in zip(got, want):
                np.testing.assert_array_equal(a, b)
        child.proc.kill()
        child.proc.wait()
        got, why = render_open3d(scenes, child)                   # a fresh child instead
        assert got is not None, why
        np.testing.assert_array_equal(got[1], fresh[1])
    finally:
        child.close()
    assert not child.alive()


def test_a_pass_sampled_finer_than_the_step_is_swept_about_ten_times_a_mm():
    """The judge merges a dense pass's positions (sub-0.1 mm apart) but keeps every
    position of a pass whose points are a step or more apart."""
    m = SurfaceModel.from_mesh(plate())
    coarse = line_pass(20.0, 100.0, 40.0, spacing=5.0)
    exact = sweep_positions(coarse, 1.0)
    merged = sweep_positions(coarse, 1.0, merge=True)
    np.testing.assert_array_equal(exact.points, merged.points)
    dense = line_pass(20.0, 100.0, 40.0, spacing=0.002)              # 40,001 points on 80 mm
    assert len(sweep_positions(dense, 1.0)) == len(dense)
    few = sweep_positions(dense, 1.0, merge=True)
    assert 790 <= len(few) <= 820                                      # ~10 per mm, the end kept
    np.testing.assert_allclose(few.points[-1], dense.points[-1])
    a = judge(m, plan_of(coarse), SpeedConfig())
    b = judge(m, plan_of(dense), SpeedConfig())
    assert b.sweep_points.shape[0] == len(few)
    assert abs(a.coverage - b.coverage) < 5e-4 and abs(a.edge_coverage - b.edge_coverage) < 5e-4


def test_surface_cache_builds_a_content_once():
    """The job's surface cache: the same arrays (another copy) give the same model,
    other content (a moved vertex, a support mask) a new one; least recently used dropped."""
    from ndi_studio.coverage.surface_cache import SurfaceCache

    m = plate(20, 10)
    V, T = np.asarray(m.vertices).copy(), np.asarray(m.triangles).copy()
    cache = SurfaceCache(size=2)
    a = cache.model(V, T)
    assert cache.model(V.copy(), T.copy()) is a and (cache.hits, cache.builds) == (1, 1)
    V2 = V.copy()
    V2[5, 2] += 1e-9
    b = cache.model(V2, T)
    assert b is not a and cache.builds == 2
    support = np.ones(len(T), dtype=bool)
    support[0] = False
    c = cache.model(V, T, support)
    assert c is not a and not c.support[0] and cache.builds == 3
    assert cache.model(V, T) is not a and cache.builds == 4        # a was the least recently used
    np.testing.assert_array_equal(cache.model(V, T).areas, a.areas)


def test_edge_band_and_boundary_edges_agree_with_the_exact_measures():
    """The edge band (measured only where in doubt) is the set the exact distances give,
    and the boundary edges those np.unique counts once, on a bumpy plate with holes cut."""
    from ndi_studio.geometry import boundary_edges

    m = plate(60, 40)
    V = np.asarray(m.vertices).copy()
    V[:, 2] = 3.0 * np.sin(V[:, 0] / 7.0) * np.cos(V[:, 1] / 5.0)
    T = np.asarray(m.triangles)
    rng = np.random.default_rng(3)
    T = T[rng.random(len(T)) > 0.03]                       # pinholes: many short boundary loops
    sm = SurfaceModel(V, T)
    for r in (0.3, 1.0, 2.5, 8.0, 16.0):
        np.testing.assert_array_equal(sm.boundary_within(r), np.isfinite(sm.boundary_distance_within(r)))
    e = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    u, n = np.unique(e, axis=0, return_counts=True)
    np.testing.assert_array_equal(boundary_edges(T), u[n == 1])
    assert len(boundary_edges(np.array([[0, 1, 2]]))) == 3 and len(boundary_edges(np.array([[0, 0, 1], [2, 2, 2]]))) == 0
