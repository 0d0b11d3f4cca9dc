"""Scan directions (eq. 1–2), boundary loop, corners (eq. 3), primary edges, pass count."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndi_studio.surface.boundary import boundary_edges, chain_loops, clean_topology, outer_loop, signed_area
from ndi_studio.edgefit.corners import corners_from_overrides, detect_corners, extreme_split, turning_angles
from ndi_studio.surface.directions import scan_axes
from ndi_studio.edgefit.pass_count import pass_count, slice_widths
from ndi_studio.edgefit.primary_edges import primary_edges
from ndi_studio.errors import NdiError
from tests.helpers.planner_meshes import cylinder_height, ellipse, panel, rectangle


def _arrays(m):
    return np.asarray(m.vertices, float), np.asarray(m.triangles, np.int64)


def _rot2(poly, deg, c=(0.0, 0.0)):
    a = math.radians(deg)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return (poly - c) @ R.T + c


# ------------------------------------------------------------------ directions
def test_pca_axes_of_a_rotated_plate_with_deterministic_signs():
    m = panel(_rot2(rectangle(120, 60), 150.0), h=2.0)   # long side at 150° → ±(cos 150, sin 150)
    v, t = _arrays(m)
    ax = scan_axes(v, t)
    assert abs(abs(ax.v1 @ [math.cos(math.radians(150)), math.sin(math.radians(150)), 0]) - 1) < 1e-3
    assert ax.v1[0] > 0                         # along +x of the base
    assert np.allclose(ax.v3, [0, 0, 1])        # out of the part, towards the probe
    assert np.allclose(np.cross(ax.v3, ax.v1), ax.v2)
    assert ax.eigenvalues[0] >= ax.eigenvalues[1] >= ax.eigenvalues[2] >= 0   # λ3 ≈ 0 is fine
    assert ax.eigenvalues[2] < 1e-9
    # λ1 = a²/12 for a uniform strip of length a (vertex PCA ≈ area PCA at fine meshes)
    assert ax.eigenvalues[0] == pytest.approx(120**2 / 12, rel=0.03)


def test_pca_v3_faces_the_probe_whatever_the_winding_and_square_parts_use_base_x():
    m = panel(rectangle(80, 80), h=2.0, flip=True)    # normals pointing down
    v, t = _arrays(m)
    ax = scan_axes(v, t)
    assert ax.v3[2] > 0.999
    assert ax.in_plane_ambiguous and np.allclose(ax.v1, [1, 0, 0], atol=1e-9)
    with pytest.raises(NdiError):
        scan_axes(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]]))


# ------------------------------------------------------------------ boundary
def test_boundary_loop_follows_topology_on_a_non_star_shaped_outline():
    # a U shape: angle sorting around the centroid would interleave its arms
    u = np.array([[0, 0], [100, 0], [100, 60], [70, 60], [70, 20], [30, 20], [30, 60], [0, 60]], float)
    m = panel(u, h=2.0)
    v, t = _arrays(m)
    ax = scan_axes(v, t)
    loop = outer_loop(v, t, ax.project)
    assert loop.n_loops == 1
    closed = np.vstack([loop.points, loop.points[:1]])
    assert np.linalg.norm(np.diff(closed, axis=0), axis=1).max() < 2.5   # consecutive neighbours only
    assert loop.length_mm == pytest.approx(100 + 60 + 30 + 40 + 40 + 40 + 30 + 60, rel=1e-9)
    assert signed_area(loop.xy) > 0                                     # counter-clockwise from +v3


def test_boundary_welds_stl_duplicates_and_picks_the_outer_loop_of_a_holed_part():
    outer = panel(rectangle(60, 40), h=2.0)
    v, t = _arrays(outer)
    # STL style: every triangle has its own three vertices
    vs = v[t].reshape(-1, 3)
    ts = np.arange(len(vs)).reshape(-1, 3)
    c = clean_topology(vs, ts)
    assert len(c.vertices) == len(v) and c.welded == len(vs) - len(v)
    assert len(boundary_edges(c.triangles)) == len(boundary_edges(t))
    # drop a patch in the middle → two loops; the outer is chosen
    cen = v[t].mean(axis=1)
    keep = np.linalg.norm(cen[:, :2], axis=1) > 8
    loops = chain_loops(boundary_edges(t[keep]))
    assert len(loops) == 2
    ax = scan_axes(v, t)
    loop = outer_loop(v, t[keep], ax.project)
    assert loop.n_loops == 2 and loop.warnings
    assert loop.length_mm == pytest.approx(200.0, rel=1e-6)


def test_closed_or_empty_meshes_are_user_errors():
    with pytest.raises(NdiError):
        clean_topology(np.zeros((0, 3)), np.zeros((0, 3), int))
    # a tetrahedron has no boundary
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    t = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    with pytest.raises(NdiError):
        outer_loop(v, t, lambda p: p[:, :2])


# ------------------------------------------------------------------ corners
def _loop_of(outline, h=1.0, noise=0.0):
    m = panel(outline, h=h)
    v, t = _arrays(m)
    ax = scan_axes(v, t)
    loop = outer_loop(v, t, ax.project)
    xy = loop.xy.copy()
    if noise:
        xy += np.random.default_rng(3).normal(scale=noise, size=xy.shape)
    return loop, xy, ax


def test_rectangle_corners_are_found_even_on_a_noisy_outline():
    for noise in (0.0, 0.3):
        loop, xy, ax = _loop_of(rectangle(200, 120), noise=noise)
        c = detect_corners(xy, window_mm=10.0, min_turn_deg=30.0)
        assert len(c.index) == 4, noise
        got = np.sort(np.round(np.abs(loop.xy[c.index]), 0), axis=0)
        assert np.allclose(got, [[100, 60]] * 4, atol=1.5)
        assert np.all(np.abs(c.turn_deg - 90) < 12)


def test_turning_window_is_in_millimetres_not_vertices():
    # the same outline at two vertex densities gives the same turning angles
    loop1, xy1, _ = _loop_of(rectangle(100, 60), h=1.0)
    loop2, xy2, _ = _loop_of(rectangle(100, 60), h=2.5)
    a1 = np.degrees(turning_angles(xy1, 10.0))
    a2 = np.degrees(turning_angles(xy2, 10.0))
    assert a1.max() == pytest.approx(a2.max(), abs=3.0)


def test_ellipse_has_no_clear_corners_and_splits_at_its_v1_extremes():
    loop, xy, ax = _loop_of(ellipse(150, 60, n=600), h=2.0)
    c = detect_corners(xy, 10.0, 30.0)
    assert len(c.index) == 0 or primary_edges(loop.points, xy, c.index) is None
    ext = extreme_split(xy)
    assert len(ext) == 2
    assert np.allclose(np.abs(xy[ext, 0]), 150, atol=0.5) and np.allclose(xy[ext, 1], 0, atol=2.0)
    pe = primary_edges(loop.points, xy, ext)
    assert pe is not None
    assert xy[pe.e1, 1].mean() < 0 < xy[pe.e2, 1].mean()
    assert np.all(np.diff(xy[pe.e1, 0]) > -1e-9) and np.all(np.diff(xy[pe.e2, 0]) > -1e-9)


def test_operator_overrides_by_point_and_by_vertex_id():
    loop, xy, ax = _loop_of(rectangle(200, 120))
    pts = [(100.4, 59.6, 0.0), (-100.0, 60.0, 0.0), (-99.5, -60.0, 0.0), (100.0, -60.0, 0.0)]
    c = corners_from_overrides(pts, loop.ids, loop.points, xy, 10.0, 5.0)
    assert len(c.index) == 4 and c.source == "override"
    ids = [int(loop.ids[i]) for i in c.index]
    c2 = corners_from_overrides(ids, loop.ids, loop.points, xy, 10.0, 5.0)
    assert np.array_equal(c.index, c2.index)
    with pytest.raises(NdiError):
        corners_from_overrides([(0.0, 0.0, 0.0), (100, 60, 0)], loop.ids, loop.points, xy, 10.0, 5.0)
    with pytest.raises(NdiError):
        corners_from_overrides([ids[0]], loop.ids, loop.points, xy, 10.0, 5.0)


# ------------------------------------------------------------------ primary edges
def test_primary_edges_are_the_long_sides_ordered_along_v1():
    loop, xy, ax = _loop_of(_rot2(rectangle(300, 100), 20.0))
    c = detect_corners(xy, 10.0, 30.0)
    pe = primary_edges(loop.points, xy, c.index)
    assert pe is not None
    for e, side in ((pe.e1, -1), (pe.e2, 1)):
        length = np.linalg.norm(np.diff(loop.points[e], axis=0), axis=1).sum()
        assert length == pytest.approx(300, abs=1.0)
        assert np.sign(xy[e, 1].mean()) == side
        assert xy[e[-1], 0] > xy[e[0], 0]
    roles = sorted(e.role for e in pe.edges)
    assert roles == ["", "", "E1", "E2"]


# ------------------------------------------------------------------ pass count
def test_pass_count_of_a_flat_200_mm_plate_is_7():
    m = panel(rectangle(300, 200), h=2.0)
    v, t = _arrays(m)
    ax = scan_axes(v, t)
    prof = slice_widths(v, t, ax.origin, ax.v1, ax.v2, 2.0)
    assert prof.max_width == pytest.approx(200.0, abs=1e-6)
    assert pass_count(prof.max_width, 32.0) == 7
    assert pass_count(192.0, 32.0) == 6 and pass_count(192.01, 32.0) == 7 and pass_count(5.0, 32.0) == 1


def test_pass_count_follows_the_curvilinear_width_of_a_curved_panel():
    R, half = 150.0, 95.0   # projected width 190 → 6 passes; arc width 2R·asin(95/150) ≈ 205.6 → 7
    m = panel(rectangle(300, 2 * half), height=cylinder_height(R), h=1.5)
    v, t = _arrays(m)
    ax = scan_axes(v, t)
    prof = slice_widths(v, t, ax.origin, ax.v1, ax.v2, 2.0)
    arc = 2 * R * math.asin(half / R)
    assert prof.max_width == pytest.approx(arc, rel=2e-3)
    assert prof.projected.max() == pytest.approx(190.0, abs=0.5)
    assert pass_count(prof.max_width, 32.0) == 7 != pass_count(prof.projected.max(), 32.0)
